"""Image-based visual servoing of the pan/tilt head: face box -> head pan/tilt command. Pure.

Paper §1 and §4.5: the camera sits on the pan/tilt head and the head keeps the sitter's face
in view. The feature is the centre of the face box; its error to the image centre,
e = (u - c_x, v - c_y) [px], is turned into angles through the camera model (pinhole, square
pixels, focal length f = (H / 2) / tan(fovy / 2) from betty.yaml `camera`):

    theta = atan(e / f)                       (the inverse of the pure-rotation interaction)
    q_dot = gain * S * theta                  (S: image axis -> joint direction, see below)
    q_cmd <- clip(q_cmd + clip(q_dot * dt, +-max_rate * dt), joint limits)

that is the classic IBVS law v = -lambda L^+ e for a camera that only rotates, with a rate
limit on each joint and the joint limits of betty.yaml. An axis whose error is inside the
deadband (a fraction of the image width) does not move, so the head rests on a still face.
dt is the time between the frames' stamps (the camera's clock: sim time in the twin), capped
at `max_dt_s` so a stalled stream never turns into one big jump.

Head geometry (betty_description/mjcf.py): image right is the robot's right (+z); head_pan
turns about +y, so a positive pan looks to the robot's left: a face right of centre needs a
negative pan. head_tilt turns about +z, positive looks up: a face below centre (v > c_y)
needs a negative tilt. Hence S = diag(-1, -1).

No face: the command holds (nothing moves). After `lost_timeout_s` without a face the head
returns to its home pose (betty.yaml `poses.home`) at the rate limit, then rests.

    ctl = HeadTracker.from_robot(default())
    step = ctl.update(t_s, box)               # box (x, y, w, h) [px] or None
    if step.moved: send(step.q_rad)           # (2,) head_pan, head_tilt [rad]
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

JOINTS = ('head_pan', 'head_tilt')
IMAGE_TO_JOINT_SIGN = np.array([-1.0, -1.0])     # S: (u, v) error -> (pan, tilt) direction
HOME_TOLERANCE_RAD = 0.01   # at home within two AX-12 position units (servo sag is not a move)

TRACKING = 'tracking'      # a face is seen; the head moves toward it (or rests in the deadband)
HOLD = 'hold'              # no face since less than lost_timeout_s: the head holds still
HOMING = 'homing'          # no face for lost_timeout_s: on the way home
HOME = 'home'              # at home, no face: rests
IGNORED = 'ignored'        # a frame older than the last one: nothing changes


@dataclasses.dataclass(frozen=True)
class TrackerConfig:
    """Tuning of the servo loop (the node's parameters of the same names)."""
    gain_per_s: float = 3.0         # IBVS gain lambda [1/s]: joint speed per rad of error
    deadband_frac: float = 0.02     # no motion on an axis while |error| < this x image width
    max_rate_rad_s: float = 1.0     # rate limit of each head joint [rad/s]
    lost_timeout_s: float = 2.0     # no face this long [s]: return home
    max_dt_s: float = 0.25          # longest frame interval integrated at once [s]

    def __post_init__(self):
        for name in ('gain_per_s', 'max_rate_rad_s', 'lost_timeout_s', 'max_dt_s'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        d = self.deadband_frac
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0 <= d < 0.5:
            raise ValueError(f'deadband_frac must be in [0, 0.5) (a fraction of the image '
                             f'width), got {d!r}')


@dataclasses.dataclass(frozen=True)
class CameraModel:
    """Pinhole camera of betty.yaml `camera` (square pixels, principal point at the centre)."""
    width_px: int
    height_px: int
    fovy_rad: float

    def __post_init__(self):
        if not (self.width_px > 0 and self.height_px > 0):
            raise ValueError(f'camera size must be > 0, got {self.width_px}x{self.height_px}')
        if not 0 < self.fovy_rad < math.pi:
            raise ValueError(f'camera fovy_rad must be in (0, pi), got {self.fovy_rad!r}')

    @property
    def focal_px(self) -> float:
        return 0.5 * self.height_px / math.tan(0.5 * self.fovy_rad)

    @property
    def centre_px(self) -> np.ndarray:
        return np.array([0.5 * self.width_px, 0.5 * self.height_px])

    def angles_rad(self, error_px) -> np.ndarray:
        """(..., 2) image error (u - c_x, v - c_y) [px] -> (..., 2) angles atan(e / f) [rad]."""
        return np.arctan(np.asarray(error_px, float) / self.focal_px)


@dataclasses.dataclass(frozen=True)
class Step:
    """The outcome of one frame."""
    q_rad: np.ndarray               # (2,) head_pan, head_tilt command [rad]
    moved: bool                     # the command changed (send it)
    mode: str                       # TRACKING, HOLD, HOMING, HOME or IGNORED
    error_px: np.ndarray | None     # (2,) face centre - image centre [px], None without face
    error_frac: float | None        # |error| / image width, None without face
    at_limit: bool                  # a joint limit cut the command


def box_centre_px(box, camera: CameraModel) -> np.ndarray:
    """(x, y, w, h) face box [px] -> (2,) its centre; ValueError if it is not a box inside
    the image."""
    try:
        x, y, w, h = (float(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f'face box must be (x, y, w, h) numbers, got {box!r}') from None
    if not all(math.isfinite(v) for v in (x, y, w, h)) or w <= 0 or h <= 0:
        raise ValueError(f'face box {box!r} needs finite values and w, h > 0')
    cx, cy = x + 0.5 * w, y + 0.5 * h
    if not (0 <= cx <= camera.width_px and 0 <= cy <= camera.height_px):
        raise ValueError(f'face box {box!r} has its centre outside the '
                         f'{camera.width_px}x{camera.height_px} image')
    return np.array([cx, cy])


def choose_face(boxes, previous=None):
    """The face to follow among (x, y, w, h) boxes: the one whose centre is nearest the
    previous face's (a second face or a false detection elsewhere in the frame does not
    pull the head away), else the largest. None if there is none."""
    boxes = [tuple(b) for b in boxes]
    if not boxes:
        return None
    if previous is None:
        return max(boxes, key=lambda b: (b[2] * b[3], -b[1], -b[0]))
    px, py = previous[0] + 0.5 * previous[2], previous[1] + 0.5 * previous[3]
    return min(boxes, key=lambda b: (b[0] + 0.5 * b[2] - px) ** 2
               + (b[1] + 0.5 * b[3] - py) ** 2)


class HeadTracker:
    """The IBVS loop's state: the pan/tilt command and when a face was last seen."""

    def __init__(self, camera: CameraModel, limits_rad, home_rad,
                 config: TrackerConfig = TrackerConfig()):
        self.camera = camera
        self.config = config
        self.limits_rad = np.asarray(limits_rad, float).reshape(2, 2)   # rows: pan, tilt
        if not np.all(self.limits_rad[:, 0] < self.limits_rad[:, 1]):
            raise ValueError(f'joint limits must be (min < max) per joint, got {limits_rad!r}')
        self.home_rad = np.clip(np.asarray(home_rad, float).reshape(2),
                                self.limits_rad[:, 0], self.limits_rad[:, 1])
        self.reset(self.home_rad)

    @classmethod
    def from_robot(cls, robot, config: TrackerConfig = TrackerConfig()) -> 'HeadTracker':
        """Camera model, joint limits and home pose from the robot table (betty.yaml)."""
        cam = robot.camera
        joints = [robot.joint(n) for n in JOINTS]
        home_all = dict(zip(robot.joint_names, robot.pose('home')))
        return cls(CameraModel(cam.width_px, cam.height_px, cam.fovy_rad),
                   [(j.min_rad, j.max_rad) for j in joints], [home_all[n] for n in JOINTS],
                   config)

    def reset(self, q_rad) -> None:
        """Start from head position q_rad (2,) [rad] (e.g. the measured joint state)."""
        self.q_rad = np.clip(np.asarray(q_rad, float).reshape(2),
                             self.limits_rad[:, 0], self.limits_rad[:, 1])
        self.last_t_s = None
        self.seen_s = None              # last face seen (or first frame) [s]
        self.mode = HOME if np.all(np.abs(self.q_rad - self.home_rad)
                                   <= HOME_TOLERANCE_RAD) else HOLD

    def set_position(self, q_rad) -> None:
        """Take the measured head position (2,) [rad] as the command, keeping the clock (before
        the first command: the loop starts where the head is)."""
        self.q_rad = np.clip(np.asarray(q_rad, float).reshape(2),
                             self.limits_rad[:, 0], self.limits_rad[:, 1])

    def _limit(self, q):
        clipped = np.clip(q, self.limits_rad[:, 0], self.limits_rad[:, 1])
        return clipped, bool(np.any(clipped != q))

    def update(self, t_s: float, box=None) -> Step:
        """One camera frame taken at t_s [s] with the face box (x, y, w, h) [px] or None."""
        if not math.isfinite(t_s):
            raise ValueError(f'frame time must be finite, got {t_s!r}')
        cfg = self.config
        centre = None if box is None else box_centre_px(box, self.camera)  # checked first
        if self.last_t_s is not None and t_s < self.last_t_s:
            return Step(self.q_rad.copy(), False, IGNORED, None, None, False)
        dt = 0.0 if self.last_t_s is None else min(t_s - self.last_t_s, cfg.max_dt_s)
        self.last_t_s = t_s
        if self.seen_s is None:
            self.seen_s = t_s           # the lost-face timeout runs from the first frame
        max_step = cfg.max_rate_rad_s * dt
        q_old = self.q_rad.copy()
        at_limit = False
        error_px = error_frac = None
        if centre is not None:
            self.seen_s = t_s
            error_px = centre - self.camera.centre_px
            error_frac = float(np.linalg.norm(error_px) / self.camera.width_px)
            outside = np.abs(error_px) >= cfg.deadband_frac * self.camera.width_px
            theta = self.camera.angles_rad(error_px)
            dq = np.where(outside, cfg.gain_per_s * IMAGE_TO_JOINT_SIGN * theta * dt, 0.0)
            dq = np.clip(dq, -max_step, max_step)
            self.q_rad, at_limit = self._limit(self.q_rad + dq)
            self.mode = TRACKING
        else:
            at_home = bool(np.all(np.abs(self.q_rad - self.home_rad) <= HOME_TOLERANCE_RAD))
            if t_s - self.seen_s < cfg.lost_timeout_s:
                self.mode = HOME if at_home else HOLD
            elif not at_home:
                self.q_rad = self.q_rad + np.clip(self.home_rad - self.q_rad,
                                                  -max_step, max_step)
                self.mode = HOMING
                if np.allclose(self.q_rad, self.home_rad, atol=1e-9):
                    self.q_rad, self.mode = self.home_rad.copy(), HOME
            else:
                self.mode = HOME
        moved = bool(np.any(self.q_rad != q_old))
        return Step(self.q_rad.copy(), moved, self.mode, error_px, error_frac, at_limit)
