"""face_edge_node: face detection and edges for the drawing

Thin ROS adapter; the maths lives in modules that never import rclpy.
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Image


class FaceEdgeNode(Node):

    def __init__(self):
        super().__init__('face_edge_node')

        self.declare_parameter('margin', 0.25)
        self.declare_parameter('consecutive_detections', 3)
        self.declare_parameter('detection_interval_s', 1.0)

        self.edges_pub = self.create_publisher(Image, '/betty/face_edges', qos_profile_sensor_data)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Image, '/camera/image_raw', lambda m: None, qos_profile_sensor_data)
        self.create_subscription(Image, '/betty/face_image', lambda m: None, qos_profile_sensor_data)
        self.get_logger().warn('face_edge_node cannot yet: detect faces or compute edges (vision not built yet)')


def main(args=None):
    rclpy.init(args=args)
    node = FaceEdgeNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
