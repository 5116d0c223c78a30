"""sim_node: MuJoCo digital twin of Betty

Thin ROS adapter; the maths lives in modules that never import rclpy.
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory


class SimNode(Node):

    def __init__(self):
        super().__init__('sim_node')

        self.declare_parameter('protocol', 'full10')
        self.declare_parameter('real_time_factor', 1.0)

        self.joint_pub = self.create_publisher(JointState, '/joint_states', 10)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointTrajectory, '/betty/joint_trajectory', lambda m: None, 10)
        self.create_subscription(JointState, '/betty/joint_command', lambda m: None, 10)
        self.get_logger().warn('sim_node cannot yet: simulate (twin not built yet)')


def main(args=None):
    rclpy.init(args=args)
    node = SimNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
