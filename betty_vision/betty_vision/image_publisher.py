"""image_publisher: publishes a file, a folder or a webcam as sensor_msgs/Image

Thin ROS adapter; the maths lives in modules that never import rclpy.
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image


class ImagePublisher(Node):

    def __init__(self):
        super().__init__('image_publisher')

        self.declare_parameter('source', '')
        self.declare_parameter('rate_hz', 1.0)
        self.declare_parameter('topic', '/camera/image_raw')

        topic = self.get_parameter('topic').value
        self.image_pub = self.create_publisher(Image, topic, qos_profile_sensor_data)
        self.get_logger().warn('image_publisher cannot yet: read images (not built yet)')


def main(args=None):
    rclpy.init(args=args)
    node = ImagePublisher()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
