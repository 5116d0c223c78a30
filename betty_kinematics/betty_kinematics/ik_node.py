"""ik_node: drawing path to a timed joint trajectory

Thin ROS adapter; the maths lives in modules that never import rclpy.
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from trajectory_msgs.msg import JointTrajectory


class IkNode(Node):

    def __init__(self):
        super().__init__('ik_node')

        self.declare_parameter('pen_speed_m_s', 0.05)

        self.traj_pub = self.create_publisher(JointTrajectory, '/betty/joint_trajectory', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Path, '/betty/drawing_path', lambda m: None, 10)
        self.get_logger().warn('ik_node cannot yet: solve inverse kinematics (kinematics not built yet)')


def main(args=None):
    rclpy.init(args=args)
    node = IkNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
