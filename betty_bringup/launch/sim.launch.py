"""Betty on the MuJoCo twin: `ros2 launch betty_bringup sim.launch.py`.

Starts the vision, planning and kinematics nodes and sim_node. Publish a face photo on
/betty/face_image (or start image_publisher) to trigger a drawing.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    protocol = LaunchConfiguration('protocol')
    return LaunchDescription([
        DeclareLaunchArgument('protocol', default_value='full10',
                              description='paper8 (Table 1) or full10 quantisation'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0'),
        Node(package='betty_vision', executable='face_edge_node', output='screen'),
        Node(package='betty_vision', executable='path_planner_node', output='screen',
             parameters=[{'mode': 'strokes'}]),
        Node(package='betty_kinematics', executable='ik_node', output='screen'),
        Node(package='betty_sim', executable='sim_node', output='screen',
             parameters=[{'protocol': protocol,
                          'real_time_factor': LaunchConfiguration('real_time_factor')}]),
    ])
