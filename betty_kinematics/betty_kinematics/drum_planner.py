"""Drum notes -> one joint trajectory of both arms, through the IK. Pure numpy, no rclpy.

    plan = drum_planner.plan(pattern)            # a drum_pattern.Pattern
    if not plan.ok: print(plan.report())         # notes too close together: nothing to play
    plan.t_s, plan.q_rad                         # (K,), (K, 6): right then left arm joints

How (details in betty_kinematics/patterns/README.md):
1. Strike geometry per (arm, pad): the stick is the hand itself, its lowest collision point
   (the pen's nib on the right arm, the rounded end of the forearm on the left, both at the
   DH end point) strikes the pad. On each pad's disc (within `pad_margin` of its radius) the
   point used is the one furthest to the arm's own side where the IK solves the whole
   vertical strike line (raise height down to `press_m` below the surface) and the forearm
   comes down at >= `min_declination_deg`; none = the arm cannot reach that pad.
2. A strike: the hand waits `raise_m` above the pad, comes straight down at the note's
   speed (`strike_speed_m_s` x velocity / `velocity_ref`, within the dynamics range and
   the line's own limit: `strike_for`), crosses the pad surface at the beat time minus
   `lead_s` (the servo chain's lag; the hand meets the pad at the beat), goes on to
   `press_m` below the surface (the pad stops it), stays there `dwell_s` and rebounds to
   the raise height at the same speed (the servos lag the goal by tens of ms: a shorter
   press would not reach the pad).
   Between strikes an arm travels joint-linear over a via point `travel_lift_m` above both
   raise points.
   Every segment runs each joint at no more than `speed_fraction` x its servo's no-load speed
   (model.max_speeds_rad_s).
3. Arm choice per note, in time order, notes at one time together: only arms that reach the
   pad, then an assignment in which every arm is free in time (its previous strike's rebound
   + travel + this strike's down stroke fit before the beat); among those the least travel.
   A note no arm can play in time is reported (`Infeasible`: which note, the time needed and
   the time available), never dropped silently: `plan.ok` is False and the node plays
   nothing.
"""
from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from betty_description import default as _default_model
from betty_kinematics import drum_sensing
from betty_kinematics import workspace
from betty_kinematics.kinematics import elbow_position
from betty_kinematics.kinematics import ik
from betty_kinematics.kinematics import jacobian

ARMS = ('right', 'left')
SIDE = {'right': 1.0, 'left': -1.0}
APPROACH_M = 0.05            # first approach / last retreat: this high over the raise point
SAME_TIME_S = 0.001          # notes closer than this are played together
SPEED_SAFETY = 0.9           # strike points need joint speeds <= this x the limit
_GRID = 15                   # candidate strike points per pad: a 15 x 15 grid on the disc


@dataclasses.dataclass(frozen=True)
class StrikeParams:
    """The knobs of `plan`; each is a drum_node parameter of the same name."""
    raise_m: float = 0.02              # hand height above the pad before and after a strike
    strike_speed_m_s: float = 0.3      # downward hand speed when it meets the pad
    press_m: float = 0.01              # the goal goes this far below the pad surface
    dwell_s: float = 0.02              # ... and stays there this long (the servo lags)
    lead_s: float = 0.05               # the goal crosses the surface this long before the beat:
    #                                    the lag of bridge tick + servo response, measured on
    #                                    the twin (patterns/README.md); measure it on the robot
    speed_fraction: float = 0.8        # of each servo's no-load speed
    travel_lift_m: float = 0.02        # via point above both raise points between pads
    min_declination_deg: float = 20.0  # forearm below horizontal at the pad
    pad_margin: float = 0.75           # strike points within this fraction of the radius
    rest_s: float = 0.01               # pause between two motions of one arm
    sample_dt_s: float = 0.005         # spacing of the IK samples along a strike
    lead_in_s: float = 0.5             # extra time before the first note
    clearance_m: float = 0.005         # arm links from the torso and the board
    # dynamics: a note's velocity sets its impact speed, strike_speed_m_s x velocity /
    # velocity_ref, kept within these fractions of strike_speed_m_s and within what each
    # strike line's joints allow (an accent on a stretched arm is only a little harder)
    velocity_ref: float = 0.8          # Hydrogen's default velocity, the text grid's `x`
    min_speed_fraction: float = 0.5
    max_speed_fraction: float = 1.25

    def validate(self):
        for name in ('raise_m', 'strike_speed_m_s', 'press_m', 'speed_fraction',
                     'sample_dt_s', 'pad_margin', 'velocity_ref', 'min_speed_fraction',
                     'max_speed_fraction'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
        for name in ('lead_s', 'dwell_s', 'travel_lift_m', 'rest_s', 'lead_in_s',
                     'min_declination_deg', 'clearance_m'):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f'{name} must be a finite number >= 0, got {v!r}')
        if self.speed_fraction > 1.0:
            raise ValueError(f'speed_fraction must be in (0, 1], got {self.speed_fraction}')
        if self.pad_margin > 1.0:
            raise ValueError(f'pad_margin must be in (0, 1], got {self.pad_margin}')
        if self.min_speed_fraction > self.max_speed_fraction:
            raise ValueError(f'min_speed_fraction {self.min_speed_fraction} > '
                             f'max_speed_fraction {self.max_speed_fraction}')
        return self

    def down_s_at(self, speed_m_s: float) -> float:
        """Down stroke at `speed_m_s`: raise height to the surface."""
        return self.raise_m / speed_m_s

    def after_s_at(self, speed_m_s: float) -> float:
        """From the surface crossing to the end of the rebound, at `speed_m_s`."""
        return (2.0 * self.press_m + self.raise_m) / speed_m_s + self.dwell_s

    @property
    def down_s(self) -> float:
        return self.down_s_at(self.strike_speed_m_s)

    @property
    def after_s(self) -> float:
        return self.after_s_at(self.strike_speed_m_s)


@dataclasses.dataclass(frozen=True)
class StrikeGeometry:
    """How `arm` strikes `pad`: the strike line, sampled, relative to the surface crossing.

    point_m: (3,) where the hand's lowest point meets the pad; tip_offset_m: the DH end
    point stands this far above that point at contact; rel_t_s (n,), q_rad (n, 3): the
    strike from the raise height (rel_t_s[0] = -down_s) through the press to the rebound.
    """
    arm: str
    pad: str
    point_m: np.ndarray
    declination_deg: float
    tip_offset_m: float
    rel_t_s: np.ndarray
    q_rad: np.ndarray
    speed_m_s: float = 0.0          # downward speed through the pad surface
    max_speed_m_s: float = 0.0      # the fastest this line allows (SPEED_SAFETY x limits)

    @property
    def q_raise(self) -> np.ndarray:
        return self.q_rad[0]

    @property
    def down_s(self) -> float:
        """Down stroke: raise height to the surface."""
        return float(-self.rel_t_s[0])


@dataclasses.dataclass(frozen=True)
class Strike:
    """One planned hit: note index, the note, arm, pad, beat time [s] on the trajectory's
    clock, where the hand meets the pad (3,) and its planned downward speed [m/s]."""
    index: int
    note: object
    arm: str
    pad: str
    t_s: float
    point_m: np.ndarray
    speed_m_s: float


@dataclasses.dataclass(frozen=True)
class Infeasible:
    """A note that cannot be played: why, the time it needs and the time it has [s]."""
    index: int
    note: object
    reason: str            # 'too_close', 'unreachable', 'too_many_at_once', 'arms_collide'
    needed_s: float
    available_s: float
    detail: str

    def __str__(self):
        n = self.note
        head = f'note {self.index} ({n.pad} at {n.t_s:.3f} s, {n.source})'
        if self.reason == 'too_close':
            return (f'{head}: too close to the note before it on the same arm: needs '
                    f'{self.needed_s:.3f} s after it, has {self.available_s:.3f} s '
                    f'({self.detail})')
        return f'{head}: {self.detail}'


@dataclasses.dataclass(frozen=True)
class DrumPlan:
    """joint_names (6,): right arm then left arm, DH order; t_s (K,) from 0; q_rad (K, 6);
    strikes: the planned hits; infeasible: notes that cannot be played (then t_s, q_rad are
    empty); offset_s: the pattern's time 0 on the trajectory's clock."""
    joint_names: tuple
    t_s: np.ndarray
    q_rad: np.ndarray
    strikes: tuple
    infeasible: tuple
    offset_s: float
    params: StrikeParams

    @property
    def ok(self) -> bool:
        return not self.infeasible

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1]) if len(self.t_s) else 0.0

    def report(self) -> str:
        if self.ok:
            return (f'{len(self.strikes)} notes planned on '
                    f'{", ".join(sorted({s.arm for s in self.strikes}))} arm(s), '
                    f'{self.duration_s:.2f} s')
        return (f'{len(self.infeasible)} of {len(self.infeasible) + len(self.strikes)} notes '
                'cannot be played: ' + '; '.join(str(i) for i in self.infeasible))


class _Kit:
    """Per-model constants: joint limits, speed limits, hand radii."""

    def __init__(self, model, params):
        self.model = model
        self.params = params
        self.names = {arm: model.arm_joint_names(arm) for arm in ARMS}
        self.vmax = {arm: params.speed_fraction * model.max_speeds_rad_s(self.names[arm])
                     for arm in ARMS}
        self.variants = {}      # (arm, pad, speed) -> StrikeGeometry at that speed
        self.home = {arm: model.arm_pose('home', arm) for arm in ARMS}

    def move_s(self, arm, q0, q1) -> float:
        """Shortest time of a joint-linear move within the speed limits."""
        return float(np.max(np.abs(np.asarray(q1) - np.asarray(q0)) / self.vmax[arm]))


def _clear(q, arm, model, params, target=None) -> np.ndarray:
    """(..., 3) joint angles -> (...,) bool: the arm's links keep `clearance_m` from the
    torso, the board (betty_kinematics.workspace) and every pad but `target` (pads as
    boxes around their discs)."""
    gaps = workspace.clearance(q, arm, model)
    ok = (gaps['torso'] >= params.clearance_m) & (gaps['board'] >= params.clearance_m)
    t = np.linspace(0.0, 1.0, 12)
    for pad in model.drum_kit().pads:
        if pad.name == target:
            continue
        center = (pad.center_xz_m[0], pad.top_y_m - 0.5 * pad.thickness_m, pad.center_xz_m[1])
        size = (2 * pad.radius_m, pad.thickness_m, 2 * pad.radius_m)
        for a, b, radius in workspace.link_segments(q, arm, model).values():
            pts = a[..., None, :] + (b - a)[..., None, :] * t[:, None]
            gap = workspace.box_distance(pts, center, size).min(axis=-1) - radius
            ok &= gap >= params.clearance_m
    return ok


def _declination(points, q, arm, model):
    e = elbow_position(q, arm=arm, model=model)
    d = points - e
    return np.degrees(np.arcsin(np.clip(-d[..., 1] / np.linalg.norm(d, axis=-1), -1, 1)))


def strike_geometry(kit: _Kit, arm: str, pad) -> StrikeGeometry | None:
    """The strike of `arm` on `pad` (see the module docstring), None if it cannot reach."""
    p = kit.params
    m = kit.model
    r = p.pad_margin * pad.radius_m
    g = np.linspace(-r, r, _GRID)
    gx, gz = np.meshgrid(g, g, indexing='ij')
    inside = gx ** 2 + gz ** 2 <= r * r + 1e-12
    cx, cz = pad.center_xz_m
    xz = np.stack([cx + gx[inside], cz + gz[inside]], -1)
    n = len(xz)
    # the strike line of the DH end point, sampled at the heights it passes
    levels = np.array([p.raise_m, 0.5 * p.raise_m, 0.0, -p.press_m])
    # hand contact offset from the forearm direction at the surface (first guess: 0)
    surface = np.stack([xz[:, 0], np.full(n, pad.top_y_m), xz[:, 1]], -1)
    res = ik(surface, arm=arm, model=m)
    dec = _declination(surface, res.q, arm, m)
    offset = surface[:, 1] - drum_sensing.lowest_point_m(res.q, arm, m)[:, 1]
    ok = res.ok & (dec >= p.min_declination_deg)
    for level in levels:
        pts = surface + np.stack([np.zeros(n), offset + level, np.zeros(n)], -1)
        sol = ik(pts, arm=arm, model=m)
        ok &= sol.ok & _clear(sol.q, arm, m, p, target=pad.name)
    # the straight-down stroke within the joint speeds all along the line
    ok &= _line_max_speed(kit, arm, surface, offset) >= p.strike_speed_m_s
    if not ok.any():
        return None
    score = np.where(ok, SIDE[arm] * xz[:, 1] + 1e-5 * dec, -np.inf)
    best = int(np.argmax(score))
    point = surface[best]
    # refine the first guess: the declination at the raised tip sets the offset
    tip_offset = float(offset[best])
    for _ in range(4):
        sol = ik(point + [0.0, tip_offset, 0.0], arm=arm, model=m)
        if not sol.ok:
            break
        low = drum_sensing.lowest_point_m(sol.q, arm, m)
        tip_offset += float(point[1] - low[1])
    max_speed = float(_line_max_speed(kit, arm, point[None], np.array([tip_offset]))[0])
    return _sample_strike(kit, arm, pad.name, point, float(dec[best]), tip_offset,
                          p.strike_speed_m_s, max_speed)


def _line_max_speed(kit, arm, points, tip_offsets, levels: int = 7) -> np.ndarray:
    """(n, 3) surface points, (n,) DH-point offsets -> (n,) fastest straight-down hand speed
    [m/s] the joints allow (SPEED_SAFETY x the limits) all along each strike line, from the
    raise height to the press depth; 0 where the IK fails or the arm is singular."""
    p = kit.params
    n = len(points)
    heights = np.linspace(p.raise_m, -p.press_m, levels)
    pts = (points[:, None, :] + np.zeros((n, levels, 3))).copy()
    pts[..., 1] += tip_offsets[:, None] + heights[None, :]
    sol = ik(pts.reshape(-1, 3), arm=arm, model=kit.model)
    jac = jacobian(sol.q, arm=arm, model=kit.model)
    good = sol.ok & (np.abs(np.linalg.det(jac)) > 1e-9)
    per_m_s = np.full((n * levels, 3), np.inf)
    down = np.broadcast_to([0.0, -1.0, 0.0], (int(good.sum()), 3))[..., None]
    per_m_s[good] = np.abs(np.linalg.solve(jac[good], down)[..., 0])
    limit = SPEED_SAFETY * kit.vmax[arm] / np.maximum(per_m_s, 1e-12)
    return limit.min(axis=-1).reshape(n, levels).min(axis=-1)


def _sample_strike(kit, arm, pad_name, point, dec_deg, tip_offset, speed_m_s,
                   max_speed_m_s) -> StrikeGeometry | None:
    """The strike on the line above `point` at `speed_m_s`, sampled in time: down from the
    raise height, press, dwell, rebound; None if a sample leaves the IK or the speed limits."""
    p = kit.params
    m = kit.model
    v = speed_m_s
    t_down = np.arange(-p.down_s_at(v), 0.0, p.sample_dt_s)
    t_press = p.press_m / v
    t_lift = t_press + p.dwell_s
    t_up_end = p.after_s_at(v)
    rel = np.unique(np.concatenate([t_down, [0.0, t_press, t_lift],
                                    np.arange(t_lift, t_up_end, p.sample_dt_s),
                                    [t_up_end]]))
    # one sample per instant: the grid can land within rounding of a breakpoint, and two
    # samples 1e-17 s apart would read as an infinite joint speed
    rel = rel[np.concatenate([np.diff(rel) > 1e-9, [True]])]     # the later: breakpoints
    height = np.where(rel <= t_press, -v * rel,
                      np.where(rel <= t_lift, -p.press_m, -p.press_m + v * (rel - t_lift)))
    height = np.minimum(height, p.raise_m)
    pts = point + np.stack([np.zeros_like(rel), tip_offset + height, np.zeros_like(rel)], -1)
    q = np.empty((len(rel), 3))
    prev = None
    for k in range(len(rel)):
        sol = ik(pts[k], arm=arm, q_prev=prev, model=m)
        if not sol.ok:
            return None
        q[k] = prev = sol.q
    speeds = np.abs(np.diff(q, axis=0)) / np.diff(rel)[:, None]
    if np.any(speeds > kit.vmax[arm] * (1 + 1e-9)):
        return None
    return StrikeGeometry(arm, pad_name, point, dec_deg, tip_offset, rel, q, float(v),
                          max_speed_m_s)


def note_speed_m_s(params: StrikeParams, velocity: float) -> float:
    """Planned impact speed of a note of `velocity` (0..1) [m/s], before each strike line's
    own limit: strike_speed_m_s at velocity_ref, in proportion, within the dynamics range."""
    f = float(np.clip(velocity / params.velocity_ref, params.min_speed_fraction,
                      params.max_speed_fraction))
    return params.strike_speed_m_s * f


def strike_for(kit: _Kit, geo: StrikeGeometry, velocity: float) -> StrikeGeometry:
    """geo (sampled at strike_speed_m_s) at the speed a note of `velocity` asks for, capped
    at the line's own limit; speeds are rounded to 5 mm/s (one sampled strike each)."""
    want = note_speed_m_s(kit.params, velocity)
    speed = round(want / 0.005) * 0.005
    if speed > geo.max_speed_m_s:
        speed = math.floor(geo.max_speed_m_s / 0.005) * 0.005
    speed = max(speed, 0.005)
    if abs(speed - geo.speed_m_s) < 1e-9:
        return geo
    key = (geo.arm, geo.pad, speed)
    if key not in kit.variants:
        kit.variants[key] = _sample_strike(kit, geo.arm, geo.pad, geo.point_m,
                                           geo.declination_deg, geo.tip_offset_m, speed,
                                           geo.max_speed_m_s) or geo
    return kit.variants[key]


_CACHE: dict = {}


def _geometries(model, params):
    """(kit, {(arm, pad): StrikeGeometry or None}), computed once per model and params."""
    key = (id(model), params)
    hit = _CACHE.get(key)
    if hit is None or hit[0] is not model:
        kit = _Kit(model, params)
        geo = {(arm, pad.name): strike_geometry(kit, arm, pad)
               for arm in ARMS for pad in model.drum_kit().pads}
        if len(_CACHE) > 16:
            _CACHE.clear()
        hit = _CACHE[key] = (model, kit, geo)
    return hit[1], hit[2]


def reach(model=None, params=None) -> dict:
    """{(arm, pad): StrikeGeometry or None} for the model's drum kit."""
    model = model or _default_model()
    params = (params or StrikeParams()).validate()
    return _geometries(model, params)[1]


class _ArmTimeline:
    """Breakpoints (t, q) of one arm; linear in joint space between them."""

    def __init__(self, kit, arm, q0):
        self.kit, self.arm = kit, arm
        self.t = [0.0]
        self.q = [np.asarray(q0, float)]
        self.free_s = 0.0                  # when the arm is done with its last motion
        self.last_cross_s = 0.0            # surface crossing of its last strike (0: none yet)
        self.last_geo = None

    @property
    def q_now(self):
        return self.q[-1]

    def travel(self, geo):
        """[(q, duration)] legs from where the arm is to geo's raise pose."""
        kit, p = self.kit, self.kit.params
        if self.last_geo is not None and self.last_geo.pad == geo.pad:
            return []
        if self.last_geo is None:        # from the start pose: come down from high above
            high = self._above(geo, self.q_now)
            if high is None:
                return [(geo.q_raise, kit.move_s(self.arm, self.q_now, geo.q_raise))]
            return [(high, kit.move_s(self.arm, self.q_now, high)),
                    (geo.q_raise, kit.move_s(self.arm, high, geo.q_raise))]
        a, b = self.last_geo, geo
        top = max(a.point_m[1] + a.tip_offset_m, b.point_m[1] + b.tip_offset_m) \
            + p.raise_m + p.travel_lift_m
        via = 0.5 * (a.point_m + b.point_m)
        via[1] = top
        sol = ik(via, arm=self.arm, q_prev=self.q_now, model=kit.model)
        if not sol.ok or not _clear(sol.q, self.arm, kit.model, p):
            return [(geo.q_raise, kit.move_s(self.arm, self.q_now, geo.q_raise))]
        return [(sol.q, kit.move_s(self.arm, self.q_now, sol.q)),
                (geo.q_raise, kit.move_s(self.arm, sol.q, geo.q_raise))]

    def _above(self, geo, q_ref):
        """Joint angles with the hand APPROACH_M above geo's raise point, or None."""
        p = self.kit.params
        point = geo.point_m + [0.0, geo.tip_offset_m + p.raise_m + APPROACH_M, 0.0]
        sol = ik(point, arm=self.arm, q_prev=q_ref, model=self.kit.model)
        if not sol.ok or not _clear(sol.q, self.arm, self.kit.model, p):
            return None
        return sol.q

    def needed_s(self, geo):
        """Time from this arm's last strike (free_s) to its next beat on geo's pad."""
        p = self.kit.params
        legs = self.travel(geo)
        move = sum(d for _, d in legs) + p.rest_s * len(legs)
        return move + geo.down_s + p.rest_s

    def add_strike(self, geo, t_cross):
        p = self.kit.params
        start = t_cross - geo.down_s
        legs = self.travel(geo)
        t = self.free_s + p.rest_s
        for q, d in legs:
            self.t.append(t)
            self.q.append(self.q_now.copy())     # hold, then move
            t += d
            self.t.append(t)
            self.q.append(q)
            t += p.rest_s
        if start > self.t[-1] + 1e-9:
            self.t.append(start)
            self.q.append(self.q_now.copy())
        for rt, q in zip(geo.rel_t_s, geo.q_rad):
            self.t.append(t_cross + rt)
            self.q.append(q)
        self.free_s = t_cross + geo.rel_t_s[-1]
        self.last_cross_s = t_cross
        self.last_geo = geo

    def go_home(self):
        """Up from the last pad, then home; returns the time the arm is home."""
        kit, p = self.kit, self.kit.params
        legs = [kit.home[self.arm]]
        if self.last_geo is not None:
            high = self._above(self.last_geo, self.q_now)
            if high is not None:
                legs.insert(0, high)
        t = self.free_s
        for q in legs:
            t += p.rest_s
            self.t.append(t)
            self.q.append(self.q_now.copy())
            t += kit.move_s(self.arm, self.q_now, q)
            self.t.append(t)
            self.q.append(np.array(q, float))
        return t

    def sample(self, t):
        tt = np.array(self.t)
        qq = np.array(self.q)
        keep = np.concatenate([np.diff(tt) > 1e-9, [True]])     # last of equal times wins
        tt, qq = tt[keep], qq[keep]
        return np.stack([np.interp(t, tt, qq[:, j]) for j in range(3)], -1)


def plan(pattern, model=None, params=None, start_q=None) -> DrumPlan:
    """Notes of `pattern` (drum_pattern.Pattern) -> DrumPlan of both arms.

    start_q: (6,) current joint angles [rad], right arm then left arm, DH order (default:
    pose home); the trajectory starts there at time 0 and ends at home.
    """
    model = model or _default_model()
    params = (params or StrikeParams()).validate()
    kit, geo = _geometries(model, params)
    names = tuple(kit.names['right'] + kit.names['left'])
    lines = _start_lines(kit, start_q)
    schedule = _Schedule(kit, params, geo, list(pattern.notes), lines)
    for group in schedule.groups():
        schedule.add_group(group)
    infeasible = sorted(schedule.infeasible, key=lambda x: x.index)
    strikes = sorted(schedule.strikes, key=lambda s: s.index)
    offset = schedule.offset
    if infeasible:
        return DrumPlan(names, np.zeros(0), np.zeros((0, 6)), tuple(strikes),
                        tuple(infeasible), offset, params)
    t, q = _sample_timelines(lines)
    clash = _arm_clashes(model, params, t, q, strikes)
    if clash:
        return DrumPlan(names, np.zeros(0), np.zeros((0, 6)), tuple(strikes), clash, offset,
                        params)
    return DrumPlan(names, t, q, tuple(strikes), (), offset, params)


def _start_lines(kit: _Kit, start_q) -> dict:
    """(6,) start joint angles (None: home) -> {arm: _ArmTimeline}; ValueError if malformed."""
    if start_q is None:
        start_q = np.concatenate([kit.home['right'], kit.home['left']])
    start_q = np.asarray(start_q, float)
    if start_q.shape != (6,) or not np.all(np.isfinite(start_q)):
        raise ValueError(f'start_q must be 6 finite joint angles, got {start_q!r}')
    return {'right': _ArmTimeline(kit, 'right', start_q[:3]),
            'left': _ArmTimeline(kit, 'left', start_q[3:])}


def _sample_timelines(lines) -> tuple:
    """Both arms home, then sampled on one clock -> (t (K,) [s], q (K, 6) [rad])."""
    end = max(lines[a].go_home() for a in ARMS)
    t = np.unique(np.concatenate([lines['right'].t, lines['left'].t,
                                  np.arange(0.0, end, 0.02), [end]]))
    t = t[np.concatenate([np.diff(t) > 1e-6, [True]])]     # the later of near-equal times
    q = np.concatenate([lines['right'].sample(t), lines['left'].sample(t)], -1)
    return t, q


class _Schedule:
    """Arm choice of `plan` (module docstring, step 3): the notes, group by group in time
    order, onto the arms' timelines; collects the Strikes and the Infeasible notes."""

    def __init__(self, kit, params, geo, notes, lines):
        self.kit, self.params, self.geo, self.notes, self.lines = kit, params, geo, notes, lines
        self.known = set(kit.model.drum_kit().pad_names)
        self.strikes = []
        self.infeasible = []
        self.offset = self._pattern_offset()

    def _pattern_offset(self) -> float:
        """The pattern's time 0 on the trajectory's clock: every arm can reach its first pad."""
        first = {}
        for n in self.notes:
            for arm in ARMS:
                if n.pad in self.known and self.geo[(arm, n.pad)] is not None:
                    first.setdefault(arm, self.geo[(arm, n.pad)])
        lead = max([self.lines[a].needed_s(g) for a, g in first.items()] + [0.0])
        p = self.params
        return math.ceil((lead + p.lead_in_s + p.lead_s) * 10.0) / 10.0

    def strike_of(self, arm, k):
        """The strike of note k on `arm` at the note's velocity."""
        n = self.notes[k]
        return strike_for(self.kit, self.geo[(arm, n.pad)], n.velocity)

    def groups(self):
        """Lists of note indices played together (within SAME_TIME_S of the group's first)."""
        notes = self.notes
        i = 0
        while i < len(notes):
            j = i
            while j + 1 < len(notes) and notes[j + 1].t_s - notes[i].t_s < SAME_TIME_S:
                j += 1
            yield list(range(i, j + 1))
            i = j + 1

    def add_group(self, group):
        """Plays what it can of one group; every note it cannot play becomes Infeasible."""
        playable = self._playable(group)
        best = self._best_assignment(playable)
        played = set()
        if best is not None:
            _, chosen, arms = best
            for (k, _), arm in zip(chosen, arms):
                n = self.notes[k]
                g = self.strike_of(arm, k)
                t_beat = self.offset + n.t_s
                self.lines[arm].add_strike(g, t_beat - self.params.lead_s)
                self.strikes.append(Strike(k, n, arm, n.pad, t_beat, g.point_m.copy(),
                                           g.speed_m_s))
                played.add(k)
        for k, arms in playable:
            if k in played:
                continue
            if len(group) > len(ARMS) and best is not None and len(best[1]) == len(ARMS):
                self.infeasible.append(Infeasible(
                    k, self.notes[k], 'too_many_at_once', math.inf, 0.0,
                    f'{len(group)} notes at once, Betty has {len(ARMS)} hands'))
                continue
            self.infeasible.append(self._too_close(k, arms))

    def _playable(self, group) -> list:
        """[(note index, arms that reach its pad)] of the group; the rest (a second note on
        one pad, an unknown or unreachable pad) recorded as Infeasible."""
        playable = []
        pads_now = set()
        for k in group:
            n = self.notes[k]
            if n.pad in pads_now:
                self.infeasible.append(Infeasible(
                    k, n, 'too_many_at_once', math.inf, 0.0,
                    f'a second note on pad {n.pad} at the same time'))
                continue
            pads_now.add(n.pad)
            arms = [a for a in ARMS if n.pad in self.known and self.geo[(a, n.pad)] is not None]
            if not arms:
                why = (f'no pad {n.pad!r} in the drum kit' if n.pad not in self.known
                       else f'neither arm reaches pad {n.pad}')
                self.infeasible.append(Infeasible(k, n, 'unreachable', math.inf, 0.0, why))
            else:
                playable.append((k, arms))
        return playable

    def _best_assignment(self, playable):
        """(travel cost, chosen [(k, arms)], arm per chosen note) that plays the most notes
        in time with the arms apart, least travel first; None if no note fits."""
        best = None
        # try to play as many notes of the group as possible (2 arms: at most 2 notes)
        for size in range(min(len(playable), len(ARMS)), 0, -1):
            for chosen in itertools.combinations(playable, size):
                for arms in itertools.product(*[a for _, a in chosen]):
                    if len(set(arms)) < len(arms):
                        continue
                    cost = self._travel_cost(chosen, arms)
                    if cost is not None and not _arms_apart(self.kit, chosen, arms,
                                                            self.strike_of, self.lines):
                        cost = None
                    if cost is not None and (best is None or cost < best[0]):
                        best = (cost, chosen, arms)
            if best is not None:
                break
        return best

    def _travel_cost(self, chosen, arms):
        """Summed travel time [s] of the chosen notes on those arms, None if one does not
        fit in time after its arm's previous strike."""
        cost = 0.0
        for (k, _), arm in zip(chosen, arms):
            g = self.strike_of(arm, k)
            beat = self.offset + self.notes[k].t_s - self.params.lead_s
            line = self.lines[arm]
            if beat - line.free_s < line.needed_s(g) - 1e-9:
                return None
            cost += sum(d for _, d in line.travel(g))
        return cost

    def _too_close(self, k, arms) -> Infeasible:
        """Why note k (reached by `arms`) could not be played in time."""
        n = self.notes[k]
        lines = self.lines
        beat = self.offset + n.t_s - self.params.lead_s
        # the arm closest to being free explains the conflict: the time it needs from
        # its previous note to this one, and the time the pattern gives it
        options = [(lines[a].free_s - lines[a].last_cross_s
                    + lines[a].needed_s(self.strike_of(a, k)), beat - lines[a].last_cross_s, a)
                   for a in arms]
        need, have, arm = min(options, key=lambda o: o[0] - o[1])
        prev = [s for s in self.strikes if s.arm == arm]
        before = f'note {prev[-1].index} on the {arm} arm' if prev else f'{arm} arm'
        return Infeasible(
            k, n, 'too_close', need, max(have, 0.0),
            f'{arm} arm after {before}; '
            + ('the other arm is busy too' if len(arms) > 1 else
               f'only the {arm} arm reaches {n.pad}'))


def _arms_apart(kit, chosen, arms, strike_of, lines) -> bool:
    """Each chosen strike keeps `clearance_m` from the other arm: from its strike in the
    same group, or else from where the other arm stands now."""
    strike_q = {arm: strike_of(arm, k).q_rad for (k, _), arm in zip(chosen, arms)}
    for arm, q in strike_q.items():
        other = 'left' if arm == 'right' else 'right'
        if other in strike_q:
            qo = strike_q[other]
            n = min(len(q), len(qo))
            q, qo = q[:n], qo[:n]
        else:
            qo = np.broadcast_to(lines[other].q_now, q.shape)
        qr, ql = (q, qo) if arm == 'right' else (qo, q)
        if workspace.arms_gap(qr, ql, kit.model).min() < kit.params.clearance_m:
            return False
    return True


def _arm_clashes(model, params, t, q, strikes) -> tuple:
    """Infeasible entries, one per strike, where the sampled trajectory brings the two arms
    closer than `clearance_m`: each clash is charged to the strike nearest to it in time."""
    fine = np.arange(0.0, t[-1], 0.005)    # the plan is joint-linear between breakpoints
    qf = np.stack([np.interp(fine, t, q[:, j]) for j in range(6)], -1)
    gap = workspace.arms_gap(qf[:, :3], qf[:, 3:], model)
    bad = np.flatnonzero(gap < params.clearance_m)
    if not len(bad) or not strikes:
        return ()
    beats = np.array([s.t_s for s in strikes])
    nearest = np.abs(fine[bad][:, None] - beats[None, :]).argmin(axis=1)
    out = []
    for i in np.unique(nearest):
        at = bad[nearest == i]
        k = at[np.argmin(gap[at])]
        s = strikes[i]
        out.append(Infeasible(s.index, s.note, 'arms_collide', math.inf, 0.0,
                              f'the two arms would come within {1000 * gap[k]:.1f} mm of '
                              f'each other (need {1000 * params.clearance_m:.0f} mm) at '
                              f't = {fine[k]:.2f} s, while the {s.arm} arm plays it'))
    return tuple(out)


def joint_speed_excess(plan_: DrumPlan, model=None) -> float:
    """Largest segment speed of any joint as a fraction of its servo's no-load speed."""
    model = model or _default_model()
    if len(plan_.t_s) < 2:
        return 0.0
    vmax = model.max_speeds_rad_s(list(plan_.joint_names))
    v = np.abs(np.diff(plan_.q_rad, axis=0)) / np.diff(plan_.t_s)[:, None]
    return float(np.max(v / vmax))
