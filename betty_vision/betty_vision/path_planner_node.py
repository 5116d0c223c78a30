"""path_planner_node: edges to an ordered pen path (paper §4.5, eq. 14-15, Fig. 11).

Subscribes /betty/face_edges (mono8, SensorData QoS); publishes /betty/drawing_path
(nav_msgs/Path, frame torso, reliable) per the drawing-path contract (see drawing_path), and
its status on /diagnostics. Parameters: mode ('strokes' | 'dots'), pixel_distance (PD),
simplify_tol_mm, min_stroke_mm, merge_tol_mm, keep_aspect, two_opt_passes, svg_path (write
each plan as SVG there; '' = do not).
An edge image without edges gives an empty plan: an empty Path (no poses) is published so
that the graph learns the drawing is done, a WARN goes to /diagnostics, nothing crashes.
A malformed image is rejected (ERROR on /diagnostics) and the node keeps running.
Thin ROS adapter; the maths lives in planner, drawing_path, svg and metrics.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from betty_description import default as default_model
from betty_ros import cdr
from betty_ros import diagnostics
from betty_ros import node_main
from betty_vision import drawing_path
from betty_vision import image_msg
from betty_vision import metrics
from betty_vision import middleware
from betty_vision import params
from betty_vision import planner
from betty_vision import svg

DIAG_NAME = 'path_planner_node'
FRAME = 'torso'


def path_message(points_m: np.ndarray, stamp, frame_id: str = FRAME) -> bytes:
    """(M, 3) torso points [m] -> serialized nav_msgs/Path, every pose with the path's
    header and the identity orientation (written as bytes: rclpy would build ~10 Python
    objects per pose)."""
    return cdr.path_cdr(points_m, (stamp.sec, stamp.nanosec), frame_id)


class PathPlannerNode(Node):

    def __init__(self, **kwargs):
        super().__init__('path_planner_node', **kwargs)
        for name, value in params.PLANNER_DEFAULTS.items():
            self.declare_parameter(name, value)
        self.model = default_model()
        self.config = params.planner_config(self._param_values())
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self.counts = {'edge_images': 0, 'plans': 0, 'empty_plans': 0, 'rejected': 0}
        self.last_status = (diagnostics.OK, 'waiting for edges', {})
        self.path_pub = self.create_publisher(Path, '/betty/drawing_path', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Image, '/betty/face_edges', self._on_edges,
                                 qos_profile_sensor_data)
        self.create_timer(1.0, self._publish_summary)

    def _param_values(self, overrides=()) -> dict:
        values = {name: self.get_parameter(name).value for name in params.PLANNER_DEFAULTS}
        for p in overrides:
            values[p.name] = p.value
        return values

    def _validate_parameters(self, changed):
        try:
            params.planner_config(self._param_values(changed))
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, changed):
        self.config = params.planner_config(self._param_values())

    def _on_edges(self, msg):
        self.counts['edge_images'] += 1
        try:
            edge_image = image_msg.to_gray8(msg)
        except image_msg.ImageMessageError as exc:
            self.counts['rejected'] += 1
            text = f'rejected edge image on /betty/face_edges: {exc}'
            self.get_logger().error(text)
            self._report(diagnostics.ERROR, text, {})
            return
        t0 = time.perf_counter()
        try:
            plan = planner.plan(edge_image, self.model.drawing_area, self.config)
        except ValueError as exc:          # e.g. an image with no pixels at all
            self.counts['rejected'] += 1
            text = f'rejected edge image on /betty/face_edges: {exc}'
            self.get_logger().error(text)
            self._report(diagnostics.ERROR, text, {})
            return
        plan_time_s = time.perf_counter() - t0
        points_m, _ = drawing_path.plan_points(plan.strokes, self.model)
        self.path_pub.publish(path_message(points_m, self.get_clock().now().to_msg()))
        self.counts['plans'] += 1
        summary = metrics.summary(plan.strokes)
        values = {'mode': plan.mode, 'poses': len(points_m), 'plan_time_s': f'{plan_time_s:.4f}',
                  **{k: (f'{v:.1f}' if isinstance(v, float) else v) for k, v in summary.items()}}
        svg_path = self.get_parameter('svg_path').value
        if svg_path:
            try:
                svg.write_svg(svg_path, plan)
                values['svg_path'] = svg_path
            except OSError as exc:
                self.get_logger().error(f'cannot write the plan SVG to {svg_path!r}: {exc}')
        if plan.is_empty:
            self.counts['empty_plans'] += 1
            text = (f'{plan.message or "empty plan"} ({edge_image.shape[1]}x'
                    f'{edge_image.shape[0]} edge image): published an empty path')
            self.get_logger().warn(text)
            self._report(diagnostics.WARN, text, values)
            return
        text = (f'{plan.mode} plan: {summary["strokes"]} strokes, '
                f'{summary["pen_down_mm"]:.0f} mm pen down, {summary["pen_up_mm"]:.0f} mm '
                f'pen up, {len(points_m)} poses, planned in {plan_time_s * 1000:.0f} ms')
        self.get_logger().info(text)
        self._report(diagnostics.OK, text, values)

    def _report(self, level, text, values):
        self.last_status = (level, text, values)
        self._publish_status(level, text, values)

    def _publish_status(self, level, text, values):
        status = diagnostics.status(f'{DIAG_NAME}: plan', level, text,
                                    {**values, **self.counts})
        self.diag_pub.publish(diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def _publish_summary(self):
        self._publish_status(*self.last_status)


def main(args=None):
    node_main.run(PathPlannerNode, args, before_init=middleware.configure_large_images)


if __name__ == '__main__':
    main()
