"""The pure IBVS head controller: directions, deadband, rate limit, joint limits, hold and
return home, bad input, and a closed loop against a pinhole model of the head camera."""
import math

import numpy as np
import pytest

from betty_description import default
from betty_vision import head_tracker as ht

CAM = ht.CameraModel(640, 480, math.radians(45.0))


def tracker(**cfg):
    return ht.HeadTracker(CAM, [(-1.4, 1.4), (-0.6, 0.6)], [0.0, 0.0], ht.TrackerConfig(**cfg))


def box_at(u, v, size=120):
    return (u - size / 2, v - size / 2, size, size)


def test_camera_model_focal_length_from_the_field_of_view():
    assert CAM.focal_px == pytest.approx(240.0 / math.tan(math.radians(22.5)))
    assert CAM.angles_rad([CAM.focal_px, 0.0]) == pytest.approx([math.pi / 4, 0.0])
    np.testing.assert_allclose(CAM.centre_px, [320.0, 240.0])


def test_from_robot_takes_camera_limits_and_home_from_betty_yaml():
    robot = default()
    ctl = ht.HeadTracker.from_robot(robot)
    assert (ctl.camera.width_px, ctl.camera.height_px) == (robot.camera.width_px,
                                                           robot.camera.height_px)
    for row, name in zip(ctl.limits_rad, ht.JOINTS):
        assert tuple(row) == (robot.joint(name).min_rad, robot.joint(name).max_rad)
    np.testing.assert_allclose(ctl.q_rad, ctl.home_rad)


@pytest.mark.parametrize('u, v, sign', [(500, 240, (-1, 0)), (140, 240, (1, 0)),
                                        (320, 400, (0, -1)), (320, 80, (0, 1))])
def test_each_image_direction_turns_the_head_the_right_way(u, v, sign):
    ctl = tracker()
    ctl.update(0.0, box_at(u, v))               # first frame: no interval to integrate yet
    step = ctl.update(0.1, box_at(u, v))
    assert step.moved and step.mode == ht.TRACKING
    np.testing.assert_array_equal(np.sign(step.q_rad), sign)


def test_the_step_is_gain_times_angle_times_dt():
    ctl = tracker(gain_per_s=2.0, max_rate_rad_s=10.0)
    ctl.update(0.0, box_at(420, 240))
    step = ctl.update(0.05, box_at(420, 240))
    assert step.q_rad[0] == pytest.approx(-2.0 * math.atan(100 / CAM.focal_px) * 0.05)
    assert step.q_rad[1] == 0.0
    np.testing.assert_allclose(step.error_px, [100.0, 0.0])
    assert step.error_frac == pytest.approx(100 / 640)


def test_inside_the_deadband_the_head_rests():
    ctl = tracker(deadband_frac=0.05)            # 32 px
    ctl.update(0.0, box_at(340, 225))
    step = ctl.update(0.1, box_at(340, 225))
    assert not step.moved and step.mode == ht.TRACKING
    step = ctl.update(0.2, box_at(360, 225))     # u outside (40 px), v inside (15 px)
    assert step.moved and step.q_rad[0] < 0 and step.q_rad[1] == 0.0


def test_rate_limit_caps_each_joint_per_frame():
    ctl = tracker(gain_per_s=50.0, max_rate_rad_s=0.5)
    ctl.update(0.0, box_at(630, 10))
    q_prev, t_prev = ctl.q_rad.copy(), 0.0
    for t in (0.04, 0.1, 0.2):
        step = ctl.update(t, box_at(630, 10))
        dt, t_prev = t - t_prev, t
        assert np.all(np.abs(step.q_rad - q_prev) <= 0.5 * dt + 1e-12)
        assert np.abs(step.q_rad - q_prev).max() == pytest.approx(0.5 * dt)
        q_prev = step.q_rad.copy()


def test_a_long_gap_between_frames_is_capped_at_max_dt():
    ctl = tracker(gain_per_s=50.0, max_rate_rad_s=1.0, max_dt_s=0.2)
    ctl.update(0.0, box_at(600, 240))
    step = ctl.update(5.0, box_at(600, 240))
    assert step.q_rad[0] == pytest.approx(-0.2)


def test_joint_limits_hold_however_far_the_face_pulls():
    ctl = tracker(gain_per_s=20.0, max_rate_rad_s=5.0)
    t, step = 0.0, None
    for _ in range(200):
        step = ctl.update(t, box_at(639, 1))
        t += 0.1
    assert step.at_limit
    np.testing.assert_allclose(step.q_rad, [-1.4, 0.6])


def test_no_face_holds_then_returns_home_at_the_rate_limit():
    ctl = tracker(lost_timeout_s=1.0, max_rate_rad_s=0.4)
    t = 0.0
    for _ in range(30):                          # look to the right and up
        ctl.update(t, box_at(560, 100))
        t += 0.1
    q_seen = ctl.q_rad.copy()
    assert q_seen[0] < -0.1 and q_seen[1] > 0.05
    last_face_t = t - 0.1
    while t - last_face_t < 1.0 - 1e-9:          # inside the timeout: still
        step = ctl.update(t, None)
        assert step.mode == ht.HOLD and not step.moved
        np.testing.assert_array_equal(step.q_rad, q_seen)
        t += 0.1
    q_prev, modes = q_seen, []
    for _ in range(60):
        step = ctl.update(t, None)
        assert np.all(np.abs(step.q_rad - q_prev) <= 0.4 * 0.1 + 1e-12)
        assert np.all(np.abs(step.q_rad) <= np.abs(q_prev) + 1e-12)   # always toward home
        modes.append(step.mode)
        q_prev = step.q_rad
        t += 0.1
    assert ht.HOMING in modes and modes[-1] == ht.HOME
    np.testing.assert_array_equal(ctl.q_rad, [0.0, 0.0])
    assert not ctl.update(t, None).moved         # at home it rests


def test_no_face_from_the_start_leaves_the_head_where_it_is():
    ctl = tracker(lost_timeout_s=1.0)
    ctl.reset([0.3, -0.2])
    for k in range(9):
        step = ctl.update(0.1 * k, None)
        assert not step.moved and step.mode == ht.HOLD
    step = ctl.update(1.5, None)                 # the timeout runs from the first frame
    assert step.moved and step.mode == ht.HOMING


def test_a_face_again_stops_the_return_home():
    ctl = tracker(lost_timeout_s=0.5, max_rate_rad_s=0.2)
    ctl.reset([0.5, 0.0])
    for k in range(10):
        ctl.update(0.1 * k, None)
    assert ctl.mode == ht.HOMING
    step = ctl.update(1.0, box_at(320, 240))
    assert step.mode == ht.TRACKING and not step.moved


@pytest.mark.parametrize('box', [(0, 0, 0, 10), (10, 10, -5, 5), (float('nan'), 0, 5, 5),
                                 (700, 10, 50, 50), ('a', 1, 2, 3), (1, 2, 3)])
def test_a_bad_box_is_refused_and_changes_nothing(box):
    ctl = tracker()
    ctl.update(0.0, box_at(400, 240))
    before = (ctl.q_rad.copy(), ctl.last_t_s, ctl.seen_s, ctl.mode)
    with pytest.raises(ValueError, match='face box'):
        ctl.update(0.1, box)
    after = (ctl.q_rad, ctl.last_t_s, ctl.seen_s, ctl.mode)
    np.testing.assert_array_equal(before[0], after[0])
    assert before[1:] == after[1:]


def test_a_frame_older_than_the_last_is_ignored():
    ctl = tracker()
    ctl.update(1.0, box_at(400, 240))
    step = ctl.update(0.5, box_at(600, 240))
    assert step.mode == ht.IGNORED and not step.moved


@pytest.mark.parametrize('field, value', [('gain_per_s', 0.0), ('gain_per_s', float('inf')),
                                          ('max_rate_rad_s', -1.0), ('lost_timeout_s', 0),
                                          ('deadband_frac', 0.5), ('deadband_frac', -0.01),
                                          ('max_dt_s', True)])
def test_config_is_validated(field, value):
    with pytest.raises(ValueError, match=field):
        ht.TrackerConfig(**{field: value})


def _closed_loop(target_rad, ctl, frame_dt_s, delay_frames=1, duration_s=12.0):
    """A pinhole head camera: the face seen at angle target(t) - q (pan, tilt) one frame late
    (the camera's latency); -> times, |error| / width."""
    f = CAM.focal_px
    sign = ht.IMAGE_TO_JOINT_SIGN
    history = [ctl.q_rad.copy()] * (delay_frames + 1)
    ts, errs = [], []
    t = 0.0
    while t < duration_s:
        q_seen = history[-1 - delay_frames]
        offset = np.tan(sign * (target_rad(t) - q_seen)) * f
        u, v = CAM.centre_px + offset
        step = ctl.update(t, box_at(u, v))
        history.append(step.q_rad.copy())
        ts.append(t)
        errs.append(step.error_frac)
        t += frame_dt_s
    return np.array(ts), np.array(errs)


def test_closed_loop_settles_on_a_still_face_and_follows_a_moving_one():
    ctl = tracker(gain_per_s=3.0, max_rate_rad_s=1.0, deadband_frac=0.01)
    ts, errs = _closed_loop(lambda t: np.array([-0.35, 0.15]), ctl, 1 / 15)
    assert errs[0] > 0.3
    settled = ts[np.argmax(errs < 0.02)]
    assert 0 < settled < 3.0 and errs[ts > settled].max() < 0.02

    ctl = tracker(gain_per_s=3.0, max_rate_rad_s=1.0)
    moving = lambda t: np.array([0.25 * math.sin(2 * math.pi * t / 8),  # noqa: E731
                                 0.1 * math.sin(2 * math.pi * t / 6)])
    ts, errs = _closed_loop(moving, ctl, 1 / 15)
    # steady lag of a first-order loop: peak target speed / gain (0.196 rad/s / 3 = 0.065 rad)
    assert errs[ts > 2.0].max() < 0.1
    assert errs[ts > 2.0].max() > 0.01           # it lags: the loop is not a copy of the target


def test_a_head_sagging_within_the_home_tolerance_is_not_moved():
    ctl = tracker(lost_timeout_s=0.5)
    ctl.reset([0.0, -0.5 * ht.HOME_TOLERANCE_RAD])      # the servo's sag under gravity
    for k in range(20):
        step = ctl.update(0.1 * k, None)
        assert not step.moved and step.mode == ht.HOME


def test_choose_face_follows_the_previous_face_else_the_largest():
    small_near = (300, 200, 90, 90)
    big_far = (20, 20, 200, 200)
    assert ht.choose_face([small_near, big_far]) == big_far
    assert ht.choose_face([small_near, big_far], previous=(310, 190, 100, 100)) == small_near
    assert ht.choose_face([], previous=small_near) is None
