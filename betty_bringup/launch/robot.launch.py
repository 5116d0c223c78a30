"""Betty on the real robot: `ros2 launch betty_bringup robot.launch.py port:=/dev/ttyUSB0`.

The same graph as sim.launch.py with bridge_node (serial link to the CM-2+) in place of
sim_node, and image_publisher reading the webcam.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('port', default_value='/dev/ttyUSB0'),
        DeclareLaunchArgument('protocol', default_value='full10'),
        DeclareLaunchArgument('camera', default_value='0',
                              description='webcam index for image_publisher'),
        Node(package='betty_vision', executable='image_publisher', output='screen',
             parameters=[{'source': LaunchConfiguration('camera'), 'rate_hz': 2.0}]),
        Node(package='betty_vision', executable='face_edge_node', output='screen'),
        Node(package='betty_vision', executable='path_planner_node', output='screen',
             parameters=[{'mode': 'strokes'}]),
        Node(package='betty_kinematics', executable='ik_node', output='screen'),
        Node(package='betty_bridge', executable='bridge_node', output='screen',
             parameters=[{'port': LaunchConfiguration('port'),
                          'baud': 57600,
                          'protocol': LaunchConfiguration('protocol')}]),
    ])
