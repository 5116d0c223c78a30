"""face_edge_node: face detection and the portrait's line art (paper §4.5).

Subscribes /camera/image_raw (stream, SensorData QoS: a face in `consecutive_detections`
checks taken at least `detection_interval_s` apart triggers one drawing) and
/betty/face_image (reliable QoS: one image with a face triggers one drawing). Publishes the
line art of the largest face on /betty/face_edges (mono8, SensorData QoS): with
`line_method` 'fdog' (the default) the portrait pipeline of `portrait` (landmarks, subject
mask, flow-based lines, features, hatching for `style` 'sketch', at `detail`), with 'canny'
the paper's Canny edges of the face crop (`margin`). With 'fdog' the sitter's mask goes out
on /betty/face_subject (mono8, 255 = the sitter, the same pixels and header as the line
art). Status on /diagnostics (an event at once, and a summary every second).
A photo with no face publishes nothing downstream: it logs "no face found" and reports WARN.
`face_index` picks the face drawn (0 = the largest, 1 = the next, ...); every face box,
largest first, is in the status values (`boxes`). One drawing at a time (drawing_guard):
it runs from the line art sent until the hardware's `*/trajectory` status on /diagnostics
says it is over; a photo arriving meanwhile is refused with a WARN naming the running one,
or kept and drawn in turn with `while_drawing` 'queue'.
A malformed image message is rejected (ERROR on /diagnostics) and the node keeps running.
Thin ROS adapter; the maths lives in face, portrait, edges, gate and image_msg.
"""
import time

import cv2
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from betty_ros import diagnostics
from betty_ros import node_main
from betty_vision import drawing_guard
from betty_vision import edges
from betty_vision import face
from betty_vision import gate
from betty_vision import image_msg
from betty_vision import landmarks
from betty_vision import middleware
from betty_vision import params
from betty_vision import portrait

DIAG_NAME = 'face_edge_node'
FACE_IMAGE_QOS = QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE)


LINE_ART_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

class FaceEdgeNode(Node):

    def __init__(self, **kwargs):
        super().__init__('face_edge_node', **kwargs)
        for name, default in params.FACE_EDGE_DEFAULTS.items():
            self.declare_parameter(name, default)
        self.settings = params.face_edge_configs(self._param_values())
        self.gate = gate.StreamGate(self.settings.consecutive, self.settings.interval_s)
        self.guard = drawing_guard.DrawingGuard(self.settings.while_drawing,
                                                self.settings.drawing_quiet_timeout_s,
                                                self.settings.queue_depth)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self.counts = {'stream_frames': 0, 'stream_checks': 0, 'face_images': 0,
                       'faces_found': 0, 'no_face': 0, 'rejected': 0, 'published': 0,
                       'refused_while_drawing': 0, 'queued': 0}
        self.last_status = (diagnostics.OK, 'waiting for images', {})
        # one line art per drawing, kept for a reader that matches late (a live view, a
        # recorder): reliable and transient-local serve best-effort readers as well
        self.edges_pub = self.create_publisher(Image, '/betty/face_edges', LINE_ART_QOS)
        self.subject_pub = self.create_publisher(Image, '/betty/face_subject', LINE_ART_QOS)
        landmarks.load()         # the model takes ~1 s to load: not on the first photo
        face.load()              # nor the detector's first run (~0.7 s)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Image, '/camera/image_raw', self._on_stream,
                                 qos_profile_sensor_data)
        # one photo, one drawing: it must arrive whatever its size, so reliable (a plain
        # publisher's default QoS matches it); the camera stream stays SensorData
        self.create_subscription(Image, '/betty/face_image', self._on_face_image,
                                 FACE_IMAGE_QOS)
        # the hardware's trajectory status says when a drawing is over
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.create_timer(1.0, self._on_timer)

    # -- parameters -------------------------------------------------------------------------
    def _param_values(self, overrides=()) -> dict:
        values = {name: self.get_parameter(name).value for name in params.FACE_EDGE_DEFAULTS}
        for p in overrides:
            values[p.name] = p.value
        return values

    def _validate_parameters(self, changed):
        try:
            params.face_edge_configs(self._param_values(changed))
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, changed):
        self.settings = params.face_edge_configs(self._param_values())
        self.gate = gate.StreamGate(self.settings.consecutive, self.settings.interval_s)
        self.guard.mode = self.settings.while_drawing
        self.guard.queue_depth = self.settings.queue_depth
        self.guard.quiet_timeout_s = self.settings.drawing_quiet_timeout_s

    # -- one drawing at a time ----------------------------------------------------------------
    def _now_s(self) -> float:
        return time.monotonic()

    def _on_diagnostics(self, msg):
        drawing = self.guard.running is not None
        for status in msg.status:
            if status.name.startswith(DIAG_NAME):
                continue
            queued = None
            if status.name.endswith('/trajectory'):
                state = next((kv.value for kv in status.values if kv.key == 'state'), None)
                if state is not None:
                    queued = self.guard.on_hardware_state(state, self._now_s())
            elif status.name.startswith('ik_node') and status.level == diagnostics.ERROR:
                queued = self.guard.on_planning_failed(self._now_s())
            if queued is not None:
                self._draw_queued(queued)
        self._drawing_ended(drawing)

    def _on_timer(self):
        drawing = self.guard.running is not None
        queued = self.guard.next_after_timeout(self._now_s())
        if queued is not None:
            self._draw_queued(queued)
        self._drawing_ended(drawing and not self.guard.busy(self._now_s()))
        self._publish_summary()

    def _drawing_ended(self, was_drawing):
        """With rearm_after_drawing, the stream gate re-arms once a drawing is over, so a
        sitter who stays is drawn again (a booth drawing one sitter N times)."""
        if was_drawing and self.guard.running is None and self.settings.rearm_after_drawing:
            self.gate.reset()

    def _draw_queued(self, drawing):
        msg, topic = drawing.item
        self.get_logger().info(f'drawing the queued {drawing.name}')
        gray = self._decode(msg, topic)
        boxes = self._detect(gray, topic) if gray is not None else None
        if boxes:
            self._start_drawing(msg, gray, boxes, topic, drawing)

    def _admitted(self, msg, topic) -> drawing_guard.Drawing | None:
        """The Drawing of this photo if it may start now; else None (refused or queued,
        and reported)."""
        name = (f'{msg.width}x{msg.height} photo of {time.strftime("%H:%M:%S")} on {topic}')
        drawing = drawing_guard.Drawing(name, (msg, topic))
        verdict, detail = self.guard.offer(drawing, self._now_s())
        if verdict == 'draw':
            return drawing
        running = self.guard.running.name if self.guard.running else 'another photo'
        if verdict == 'queued':
            self.counts['queued'] += 1
            text = (f'queued the {name} (place {detail}): still drawing the {running}')
        else:
            self.counts['refused_while_drawing'] += 1
            text = (f'refused the {name}: still drawing the {running} (while_drawing '
                    f'{self.guard.mode}; while_drawing:=queue keeps photos for later)')
        self.get_logger().warn(text)
        self._report(diagnostics.WARN, text, {'topic': topic, 'running': running,
                                              'reason': verdict.upper()})
        return None

    # -- images -------------------------------------------------------------------------------
    def _decode(self, msg, topic):
        try:
            return image_msg.to_gray8(msg)
        except image_msg.ImageMessageError as exc:
            self.counts['rejected'] += 1
            text = f'rejected image on {topic}: {exc}'
            self.get_logger().error(text)
            self._report(diagnostics.ERROR, text, {'topic': topic})
            return None

    def _detect(self, gray, topic, photo=False):
        """-> boxes, or None (reported) if OpenCV cannot process this image. A `photo` (the
        one image of /betty/face_image) gets a second look for a smaller face."""
        try:
            if self.settings.detector == 'paper':
                return face.detect_paper(gray)
            if photo:
                return face.detect_photo(gray, self.settings.detector_config,
                                         self.settings.photo_min_face_px)
            return face.detect(gray, self.settings.detector_config)
        except (ValueError, cv2.error) as exc:
            self.counts['rejected'] += 1
            text = f'cannot detect faces in the {gray.shape} image on {topic}: {exc}'
            self.get_logger().error(text)
            self._report(diagnostics.ERROR, text, {'topic': topic})
            return None

    def _on_stream(self, msg):
        self.counts['stream_frames'] += 1
        now_s = self.get_clock().now().nanoseconds * 1e-9
        if not self.gate.due(now_s):
            return
        gray = self._decode(msg, '/camera/image_raw')
        if gray is None:
            return
        self.counts['stream_checks'] += 1
        boxes = self._detect(gray, '/camera/image_raw')
        if boxes is None:
            return
        triggered = self.gate.update(now_s, bool(boxes))
        if boxes:
            self.counts['faces_found'] += 1
        if triggered:
            self._start_drawing(msg, gray, boxes, '/camera/image_raw')

    def _on_face_image(self, msg):
        self.counts['face_images'] += 1
        gray = self._decode(msg, '/betty/face_image')
        if gray is None:
            return
        boxes = self._detect(gray, '/betty/face_image', photo=True)
        if boxes is None:
            return
        if not boxes:
            self.counts['no_face'] += 1
            text = (f'no face found in the {gray.shape[1]}x{gray.shape[0]} image on '
                    '/betty/face_image: nothing sent to the planner')
            self.get_logger().warn(text)
            self._report(diagnostics.WARN, text, {'topic': '/betty/face_image'})
            return
        self.counts['faces_found'] += 1
        self._start_drawing(msg, gray, boxes, '/betty/face_image')

    def _start_drawing(self, msg, gray, boxes, topic, drawing=None):
        """The chosen face of `boxes` drawn, if it exists and no other drawing runs."""
        ranked = ranked_faces(boxes)
        index = self.settings.face_index
        if index >= len(ranked):
            text = (f'face_index {index} asks for face {index + 1}, but the '
                    f'{gray.shape[1]}x{gray.shape[0]} image on {topic} has {len(ranked)} '
                    'face(s): nothing sent to the planner')
            self.get_logger().warn(text)
            self._report(diagnostics.WARN, text, {'topic': topic, 'reason': 'NO_SUCH_FACE',
                                                  'face_index': index,
                                                  'boxes': boxes_text(ranked)})
            return
        drawing = drawing or self._admitted(msg, topic)
        if drawing is None:
            return
        if self._publish_edges(msg, gray, ranked, ranked[index], topic):
            self.guard.started(drawing, self._now_s())

    def _publish_edges(self, msg, gray, boxes, box, topic) -> bool:
        t0 = time.perf_counter()
        values = {}
        if self.settings.line_method == 'canny':
            edge_image = edges.face_edges(gray, box, self.settings.margin,
                                          self.settings.edge_config)
        else:
            try:
                art = portrait.make(self._colour(msg, gray), box,
                                    self.settings.portrait_config)
            except (ValueError, cv2.error) as exc:
                self.counts['rejected'] += 1
                text = f'cannot make the line art of face {box} on {topic}: {exc}'
                self.get_logger().error(text)
                self._report(diagnostics.ERROR, text, {'topic': topic})
                return False
            edge_image = art.line_art
            subject = image_msg.fill_message(
                Image(), art.subject.astype('uint8') * 255, 'mono8')
            subject.header = msg.header
            self.subject_pub.publish(subject)
            values = {'style': self.settings.portrait_config.style,
                      'detail': self.settings.portrait_config.detail,
                      'subject_fraction': f'{art.subject.mean():.3f}',
                      'frame_px': ' '.join(f'{v:.1f}' for v in art.frame),
                      **{k: f'{v:.4f}' for k, v in art.timings_s.items()}}
        out = image_msg.fill_message(Image(), edge_image, 'mono8')
        out.header = msg.header
        self.edges_pub.publish(out)
        self.counts['published'] += 1
        text = (f'face {box} (x, y, w, h) in the image on {topic}: published '
                f'{edge_image.shape[1]}x{edge_image.shape[0]} line art '
                f'({self.settings.line_method})')
        self.get_logger().info(text)
        self._report(diagnostics.OK, text, {
            'topic': topic, 'faces': len(boxes), 'edge_pixels': int((edge_image > 0).sum()),
            'face_index': self.settings.face_index, 'boxes': boxes_text(boxes),
            'edges_time_s': f'{time.perf_counter() - t0:.4f}', **values})
        return True

    def _colour(self, msg, gray):
        """The image in colour (BGR) when the message has colour, else its grey."""
        try:
            return image_msg.to_bgr8(msg)
        except image_msg.ImageMessageError:
            return gray

    # -- diagnostics ----------------------------------------------------------------------------
    def _report(self, level, text, values):
        self.last_status = (level, text, values)
        self._publish_status(level, text, values)

    def _publish_status(self, level, text, values):
        status = diagnostics.status(f'{DIAG_NAME}: input', level, text,
                                    {**values, **self.counts})
        self.diag_pub.publish(diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def _publish_summary(self):
        self._publish_status(*self.last_status)


def ranked_faces(boxes) -> list:
    """(x, y, w, h) boxes -> largest area first (ties: top, then left)."""
    return sorted((tuple(int(v) for v in b) for b in boxes),
                  key=lambda b: (-b[2] * b[3], b[1], b[0]))


def boxes_text(boxes) -> str:
    """[(x, y, w, h), ...] -> 'x,y,w,h x,y,w,h' (a DiagnosticStatus value)."""
    return ' '.join(','.join(str(int(v)) for v in b) for b in boxes)


def main(args=None):
    node_main.run(FaceEdgeNode, args, before_init=middleware.configure_large_images)


if __name__ == '__main__':
    main()
