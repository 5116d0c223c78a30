"""The head camera stream and the sitter: frames at a rate in sim time with the camera model
of betty.yaml, the photo upright and unmirrored, the head's pan and tilt moving the view,
the scripted path, the default scene without a sitter, and sim_node publishing the stream."""
import os
import time

os.environ.setdefault('MUJOCO_GL', 'egl')   # before mujoco is imported (through betty_sim)

from betty_sim.camera_stream import HeadCameraStream  # noqa: E402
from betty_sim.camera_stream import image_fields  # noqa: E402
from betty_sim.sitter import Sitter  # noqa: E402
from betty_sim.sitter import SitterPath  # noqa: E402
from betty_sim.sitter import photo_texture  # noqa: E402
from betty_sim.twin import Twin  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from betty_description import default  # noqa: E402
from betty_description import mjcf  # noqa: E402


def quadrant_photo():
    """A 200x200 BGR test card: red top-left, green top-right, blue bottom-left, white
    bottom-right."""
    img = np.zeros((200, 200, 3), np.uint8)
    img[:100, :100] = (0, 0, 255)
    img[:100, 100:] = (0, 255, 0)
    img[100:, :100] = (255, 0, 0)
    img[100:, 100:] = (255, 255, 255)
    return img


@pytest.fixture(scope='module')
def card_twin():
    still = SitterPath((0.45, 0.16, 0.0))          # level with the camera, straight ahead
    twin = Twin(sitter=Sitter(quadrant_photo(), still), ink=False, contacts=False)
    stream = HeadCameraStream(twin, 10.0)
    yield twin, stream
    stream.close()


def centroid(mask):
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()]) if xs.size else None


def colour_mask(rgb, channel):
    """Pixels where one RGB channel dominates (the card's red/green/blue quadrants)."""
    c = rgb.astype(int)
    others = [k for k in range(3) if k != channel]
    return (c[..., channel] > 120) & (c[..., others[0]] < 80) & (c[..., others[1]] < 80)


def test_frames_follow_the_rate_in_sim_time_with_the_camera_model(card_twin):
    twin, stream = card_twin
    twin.reset()
    stream.restart()
    stamps = []
    for _ in range(100):                              # 2 s of sim time in 20 ms chunks
        twin.advance(0.02)
        if stream.due():
            t, rgb = stream.grab()
            stamps.append(t)
    cam = default().camera
    assert rgb.shape == (cam.height_px, cam.width_px, 3) and rgb.dtype == np.uint8
    assert 19 <= len(stamps) <= 21
    np.testing.assert_allclose(np.diff(stamps), 0.1, atol=0.021)
    assert stamps[-1] <= twin.time_s


def test_a_sim_that_jumps_ahead_gets_one_frame_not_a_backlog(card_twin):
    twin, stream = card_twin
    stream.restart()
    twin.advance(0.02)
    assert stream.due()
    stream.grab()
    twin.advance(0.55)                                # five frame times pass at once
    skipped = stream.skipped
    assert stream.due()
    stream.grab()
    assert not stream.due()
    assert stream.skipped - skipped == 4


def test_the_photo_is_upright_and_not_mirrored(card_twin):
    twin, stream = card_twin
    twin.on_joint_command(['head_pan', 'head_tilt'], [0.0, 0.0])
    twin.advance(0.5)
    rgb = stream.renderer.render()
    red, green, blue = (centroid(colour_mask(rgb, k)) for k in (0, 1, 2))
    assert red is not None and green is not None and blue is not None
    assert red[0] < green[0] and abs(red[1] - green[1]) < 5      # top row: red left of green
    assert blue[1] > red[1] and abs(blue[0] - red[0]) < 5        # blue below red
    centre = np.array([rgb.shape[1] / 2, rgb.shape[0] / 2])
    card = (red + green + blue) / 3
    assert np.abs(card - centre).max() < 0.2 * rgb.shape[1]      # the card is straight ahead


def test_pan_and_tilt_move_the_view_as_the_head_tracker_assumes(card_twin):
    """Positive pan looks to the robot's left: the card moves to the image right. Positive
    tilt looks up: the card moves down (betty_vision.head_tracker.IMAGE_TO_JOINT_SIGN)."""
    twin, stream = card_twin
    where = {}
    for q in ((0.0, 0.0), (0.2, 0.0), (0.0, 0.15)):
        twin.on_joint_command(['head_pan', 'head_tilt'], list(q))
        twin.advance(1.0)
        pan, tilt = twin.joint_state()[0][:2]
        assert (pan, tilt) == pytest.approx(q, abs=0.01)
        where[q] = centroid(colour_mask(stream.renderer.render(), 0))
    f = 0.5 * default().camera.height_px / np.tan(0.5 * default().camera.fovy_rad)
    shift_pan = where[(0.2, 0.0)] - where[(0.0, 0.0)]
    shift_tilt = where[(0.0, 0.15)] - where[(0.0, 0.0)]
    assert shift_pan[0] > 0.6 * f * np.tan(0.2) and abs(shift_pan[1]) < 15
    assert shift_tilt[1] > 0.6 * f * np.tan(0.15) and abs(shift_tilt[0]) < 15


def test_the_scripted_path_and_the_board_in_the_twin():
    s = mjcf.sitter_numbers()
    path = SitterPath.from_robot()
    c, a, p = (np.array(s[k]) for k in ('center_m', 'amplitude_m', 'period_s'))
    np.testing.assert_allclose(path.position_m(0.0), c + a)
    i = int(np.argmax(p))
    assert path.position_m(p[i] / 2)[i] == pytest.approx(c[i] - a[i])
    assert path.position_m(np.linspace(0, 30, 7)).shape == (7, 3)
    assert path.still().speed_max_m_s() == 0.0 and path.speed_max_m_s() > 0.0

    twin = Twin(sitter=Sitter(quadrant_photo(), path), ink=False, contacts=False)
    body = twin.model.body(mjcf.SITTER_BODY).id
    for t_s in (0.5, 3.0, 4.0):
        twin.advance(t_s - twin.time_s)
        np.testing.assert_allclose(twin.data.xpos[body], path.position_m(twin.time_s),
                                   atol=0.003)   # moved at each 50 Hz bridge tick


def test_the_default_scene_has_no_sitter():
    twin = Twin(ink=False, contacts=False)
    with pytest.raises(KeyError):
        twin.model.body(mjcf.SITTER_BODY)
    assert twin.sitter is None


def test_bad_photos_and_rates_are_refused_with_the_value(tmp_path):
    with pytest.raises(ValueError, match='cannot read an image'):
        Sitter.from_file(tmp_path / 'missing.png')
    with pytest.raises(ValueError, match='uint8 BGR'):
        photo_texture(np.zeros((10, 10), np.uint8), 64)
    with pytest.raises(ValueError, match='period_s'):
        SitterPath((0.4, 0.1, 0.0), (0.0, 0.0, 0.1), (0.0, 0.0, -1.0))
    twin = Twin(ink=False, contacts=False)
    with pytest.raises(ValueError, match='rate_hz'):
        HeadCameraStream(twin, 0.0)
    with pytest.raises(ValueError, match='no sitter'):
        Sitter(quadrant_photo()).attach(twin.model, twin.data)


def test_photo_texture_keeps_the_aspect_on_grey():
    tex = photo_texture(np.full((100, 50, 3), 255, np.uint8), 64)
    assert tex.shape == (64, 64, 3)
    assert (tex[:, :16] == 128).all() and (tex[:, 16:48] == 255).all()
    fields = image_fields(tex)
    assert fields['encoding'] == 'rgb8' and fields['step'] == 192
    assert len(fields['data']) == 64 * 192


def test_sim_node_publishes_the_head_camera_at_sim_time(tmp_path):
    from betty_sim.sim_node import SimNode
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image
    photo = tmp_path / 'card.png'
    cv2.imwrite(str(photo), quadrant_photo())
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=60 + os.getpid() % 40)   # apart from other graphs
    node = probe = None
    try:
        node = SimNode(context=ctx, parameter_overrides=[
            Parameter('camera_rate_hz', value=10.0), Parameter('sitter', value=str(photo))])
        probe = rclpy.create_node('camera_probe', context=ctx)
        frames = []
        probe.create_subscription(Image, '/camera/image_raw', frames.append,
                                  qos_profile_sensor_data)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(probe)
        deadline = time.monotonic() + 10.0
        while len(frames) < 8 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert len(frames) >= 8
        cam = default().camera
        f = frames[-1]
        assert (f.width, f.height, f.encoding) == (cam.width_px, cam.height_px, 'rgb8')
        assert f.header.frame_id == 'head_camera'
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in frames])
        gaps = np.diff(stamps)
        assert np.all(gaps > 0) and np.median(gaps) == pytest.approx(0.1, abs=0.021)
        assert stamps[-1] <= node.twin.time_s + 1e-9
        rgb = np.frombuffer(bytes(f.data), np.uint8).reshape(f.height, f.width, 3)
        assert colour_mask(rgb, 0).sum() > 1000                # the card is in view
        bad = node.set_parameters([Parameter('camera_rate_hz', value=-1.0)])[0]
        assert not bad.successful and 'camera_rate_hz' in bad.reason
    finally:
        if probe is not None:
            probe.destroy_node()
        if node is not None:
            node.destroy_node()
        ctx.try_shutdown()
