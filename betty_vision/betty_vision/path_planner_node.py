"""path_planner_node: edges to an ordered pen path

Thin ROS adapter; the maths lives in modules that never import rclpy.
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from sensor_msgs.msg import Image


class PathPlannerNode(Node):

    def __init__(self):
        super().__init__('path_planner_node')

        self.declare_parameter('mode', 'strokes')

        self.path_pub = self.create_publisher(Path, '/betty/drawing_path', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Image, '/betty/face_edges', lambda m: None, qos_profile_sensor_data)
        self.get_logger().warn('path_planner_node cannot yet: plan pen paths (planner not built yet)')


def main(args=None):
    rclpy.init(args=args)
    node = PathPlannerNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
