"""Forward kinematics, Jacobian and closed-form inverse kinematics of one Betty arm.

The chain is paper Table 2 read from betty.yaml: T_torso_hand = T_S D1 D2 D3 with
D_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), a = (0, l0, l1), alpha = (90, 90, 0) deg,
d = 0, and T_S = T_R = Trans(t0, 0, +t1) (right) or T_L = Trans(t0, 0, -t1) (left).
Multiplied out, the hand relative to the shoulder is

    rho = l0 + l1 cos(q3)            (reach of the arm along the upper arm's axis)
    h   = l1 sin(q3)                 (forearm component along the elbow axis)
    x = cos(q1) cos(q2) rho + sin(q1) h
    y = sin(q1) cos(q2) rho - cos(q1) h
    z = sin(q2) rho

The derivation of the inverse and the list of its failure reasons are in the package README.
Everything is vectorised over leading dimensions, SI units, frame torso. No rclpy here.
"""
from __future__ import annotations

import dataclasses
import enum
import functools
import math

import numpy as np

from betty_description import default as _default_model

ARMS = ('right', 'left')
TWO_PI = 2.0 * math.pi
# Points per block of the batch IK: its ~40 temporaries stay in the CPU cache.
_BLOCK = 16384


class IkReason(enum.IntEnum):
    """Why `ik` did or did not solve a point (one code per point, `IkResult.reason`)."""
    OK = 0
    NOT_FINITE = 1      # NaN or inf in the target (or in q_prev at that point)
    TOO_FAR = 2         # |p - shoulder| > l0 + l1: beyond the stretched arm
    TOO_CLOSE = 3       # |p - shoulder| < |l0 - l1|: inside the folded arm
    SHOULDER_AXIS = 4   # in the unreachable cone about the shoulder-frontal axis (see README)
    JOINT_LIMITS = 5    # geometrically reachable, but no solution within the joint limits


# The four geometric solutions, in the order of IkResult.solutions[..., k, :].
# elbow: sign of q3; shoulder 'flipped' = (q1 + pi, pi - q2, -q3) of the regular branch
# with the other elbow, i.e. the upper arm's projection on the shoulder's xy-plane points
# backward (rho cos q2 < 0).
BRANCHES = ('elbow_neg', 'elbow_pos', 'elbow_neg_flipped', 'elbow_pos_flipped')


@dataclasses.dataclass(frozen=True)
class ArmChain:
    """The numbers of one arm that the kinematics needs, read once from the model."""
    arm: str
    joint_names: tuple      # (3,) names, DH order
    l0_m: float             # upper arm, Table 2 a_2
    l1_m: float             # forearm with pen, Table 2 a_3
    shoulder_m: np.ndarray  # (3,) T_R / T_L translation, frame torso
    limits_rad: np.ndarray  # (3, 2) [min, max]
    home_rad: np.ndarray    # (3,) the arm's joints in pose 'home'

    @property
    def reach_max_m(self) -> float:
        return self.l0_m + self.l1_m

    @property
    def reach_min_m(self) -> float:
        return abs(self.l0_m - self.l1_m)


def _check_arm(arm):
    if arm not in ARMS:
        raise ValueError(f"arm must be 'right' or 'left', got {arm!r}")


def _build_chain(model, arm) -> ArmChain:
    rows = model.dh[arm]
    expected_alpha = (0.5 * math.pi, 0.5 * math.pi, 0.0)
    for i, row in enumerate(rows):
        if abs(row.d_m) > 1e-12:
            raise ValueError(f'dh.{arm}[{i}].d_m = {row.d_m}: the closed-form kinematics '
                             'needs d = 0 (paper Table 2)')
        if abs(row.alpha_rad - expected_alpha[i]) > 1e-12:
            raise ValueError(f'dh.{arm}[{i}].alpha_rad = {row.alpha_rad}: the closed-form '
                             f'kinematics needs {expected_alpha[i]} (paper Table 2)')
    if abs(rows[0].a_m) > 1e-12:
        raise ValueError(f'dh.{arm}[0].a_m = {rows[0].a_m}: the closed-form kinematics '
                         'needs a_1 = 0 (paper Table 2)')
    for i in (1, 2):
        if rows[i].a_m <= 0:
            raise ValueError(f'dh.{arm}[{i}].a_m = {rows[i].a_m}: must be > 0')
    names = tuple(row.joint for row in rows)
    home = model.pose('home')
    index = {n: i for i, n in enumerate(model.joint_names)}
    limits = model.limits_rad(list(names))
    for j, name in enumerate(names):
        lo, hi = limits[j]
        if hi - lo >= TWO_PI:
            raise ValueError(f'joint {name}: limit span {hi - lo} rad >= 2 pi is not supported')
    return ArmChain(arm=arm, joint_names=names, l0_m=rows[1].a_m, l1_m=rows[2].a_m,
                    shoulder_m=model.shoulder_offset_m(arm), limits_rad=limits,
                    home_rad=np.array([home[index[n]] for n in names]))


@functools.lru_cache(maxsize=4)
def _default_chain(arm) -> ArmChain:
    return _build_chain(_default_model(), arm)


def chain(arm: str = 'right', model=None) -> ArmChain:
    """The kinematic numbers of `arm` from `model` (default: the packaged betty.yaml)."""
    _check_arm(arm)
    if model is None:
        return _default_chain(arm)
    return _build_chain(model, arm)


def _as_points(value, name) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ValueError(f'{name} must have shape (..., 3), got shape {a.shape}')
    return a


# -- forward kinematics ----------------------------------------------------------------------
def _arm_terms(q, c):
    """The terms FK and the Jacobian share: cos/sin of each joint, the shoulder-to-hand
    reach in the arm's plane rho = l0 + l1 cos q3, its height h = l1 sin q3, u = cos q2 rho."""
    c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0])
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    c3, s3 = np.cos(q[..., 2]), np.sin(q[..., 2])
    rho = c.l0_m + c.l1_m * c3
    h = c.l1_m * s3
    return c1, s1, c2, s2, c3, s3, rho, h, c2 * rho


def fk(q, arm: str = 'right', model=None) -> np.ndarray:
    """Pen-tip position of `arm`.

    q: (..., 3) joint angles [rad], DH order (shoulder frontal, shoulder lateral, elbow)
    -> (..., 3) pen-tip position [m], frame torso.
    """
    c = chain(arm, model)
    q = _as_points(q, 'q')
    c1, s1, c2, s2, c3, s3, rho, h, u = _arm_terms(q, c)
    out = np.empty(q.shape, dtype=float)
    out[..., 0] = c1 * u + s1 * h + c.shoulder_m[0]
    out[..., 1] = s1 * u - c1 * h + c.shoulder_m[1]
    out[..., 2] = s2 * rho + c.shoulder_m[2]
    return out


def elbow_position(q, arm: str = 'right', model=None) -> np.ndarray:
    """(..., 3) joint angles [rad] -> (..., 3) elbow (DH frame 2 origin) [m], frame torso."""
    c = chain(arm, model)
    q = _as_points(q, 'q')
    c2 = np.cos(q[..., 1])
    out = np.empty(q.shape, dtype=float)
    out[..., 0] = np.cos(q[..., 0]) * c2 * c.l0_m + c.shoulder_m[0]
    out[..., 1] = np.sin(q[..., 0]) * c2 * c.l0_m + c.shoulder_m[1]
    out[..., 2] = np.sin(q[..., 1]) * c.l0_m + c.shoulder_m[2]
    return out


def dh_transforms(q, arm: str = 'right', model=None) -> np.ndarray:
    """Every DH frame of `arm` by the plain matrix product of the table (a reference path).

    q: (..., 3) joint angles [rad] -> (..., 4, 4, 4): T_torso_i for i = 0 (shoulder, T_R or
    T_L), 1, 2, 3 (pen tip), each a homogeneous 4x4 transform. Uses every a, alpha, d of
    the table as written, so it also serves tables that `fk` would refuse.
    """
    m = model if model is not None else _default_model()
    _check_arm(arm)
    q = _as_points(q, 'q')
    lead = q.shape[:-1]
    out = np.empty(lead + (4, 4, 4))
    t = np.broadcast_to(np.eye(4), lead + (4, 4)).copy()
    t[..., :3, 3] = m.shoulder_offset_m(arm)
    out[..., 0, :, :] = t
    for i, row in enumerate(m.dh[arm]):
        ct, st = np.cos(q[..., i]), np.sin(q[..., i])
        ca, sa = math.cos(row.alpha_rad), math.sin(row.alpha_rad)
        d = np.zeros(lead + (4, 4))
        d[..., 0, 0], d[..., 0, 1], d[..., 0, 2], d[..., 0, 3] = ct, -st * ca, st * sa, row.a_m * ct
        d[..., 1, 0], d[..., 1, 1], d[..., 1, 2], d[..., 1, 3] = st, ct * ca, -ct * sa, row.a_m * st
        d[..., 2, 1], d[..., 2, 2], d[..., 2, 3] = sa, ca, row.d_m
        d[..., 3, 3] = 1.0
        t = t @ d
        out[..., i + 1, :, :] = t
    return out


def jacobian(q, arm: str = 'right', model=None) -> np.ndarray:
    """Positional Jacobian d(pen tip)/dq.

    q: (..., 3) joint angles [rad] -> (..., 3, 3) [m/rad], J[..., i, j] = d p_i / d q_j,
    p in frame torso.
    """
    c = chain(arm, model)
    q = _as_points(q, 'q')
    c1, s1, c2, s2, c3, s3, rho, h, u = _arm_terms(q, c)
    x = c1 * u + s1 * h           # shoulder-relative hand position
    y = s1 * u - c1 * h
    j = np.zeros(q.shape[:-1] + (3, 3))
    j[..., 0, 0] = -y
    j[..., 1, 0] = x
    j[..., 0, 1] = -c1 * s2 * rho
    j[..., 1, 1] = -s1 * s2 * rho
    j[..., 2, 1] = c2 * rho
    j[..., 0, 2] = -c1 * c2 * h + s1 * c.l1_m * c3
    j[..., 1, 2] = -s1 * c2 * h - c1 * c.l1_m * c3
    j[..., 2, 2] = -s2 * h
    return j


# -- inverse kinematics ----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class IkResult:
    """The answer of `ik` for every target point; leading shape `...` = the targets'.

    q: (..., 3) the chosen solution [rad]. Where `ok` is False it holds the reference pose
        (q_prev, else home) so it is always finite, but it does not reach the target.
    ok: (...,) bool, the point has a solution within the joint limits.
    reason: (...,) int8 IkReason codes (0 = OK).
    solutions: (..., 4, 3) the four geometric solutions in BRANCHES order, each wrapped
        into its joint's limit window and clipped to the limits; finite everywhere, but only
        meaningful where `solutions_ok`.
    solutions_ok: (..., 4) bool, that solution reaches the target within the joint limits.
    branch: (...,) int8 index of the chosen solution in BRANCHES, -1 where not ok.
    """
    q: np.ndarray
    ok: np.ndarray
    reason: np.ndarray
    solutions: np.ndarray
    solutions_ok: np.ndarray
    branch: np.ndarray

    BRANCHES = BRANCHES

    @property
    def elbow_neg(self) -> np.ndarray:
        """(..., 3) the regular-shoulder solution with q3 <= 0."""
        return self.solutions[..., 0, :]

    @property
    def elbow_pos(self) -> np.ndarray:
        """(..., 3) the regular-shoulder solution with q3 >= 0."""
        return self.solutions[..., 1, :]

    @property
    def all_ok(self) -> bool:
        return bool(np.all(self.ok))

    def first_failure(self):
        """None if every point is ok, else (flat index, IkReason) of the first failing one."""
        bad = np.flatnonzero(~self.ok.reshape(-1))
        if bad.size == 0:
            return None
        i = int(bad[0])
        return i, IkReason(int(self.reason.reshape(-1)[i]))


# Range of the raw candidate angles before wrapping, [joint][branch] -> (lo, hi) [rad], from
# psi in [-pi, pi], alpha in [0, pi/2], beta in [-pi/2, pi/2], q3 magnitude in [0, pi]:
# a joint whose limit window (centre +- pi) contains the range needs no wrapping.
_PI = math.pi
_RAW_RANGES = (
    ((-1.5 * _PI, _PI), (-_PI, 1.5 * _PI), (-2.0 * _PI, 0.5 * _PI), (-0.5 * _PI, 2.0 * _PI)),
    ((-0.5 * _PI, 1.5 * _PI),) * 4,
    ((-_PI, 0.0), (0.0, _PI), (-_PI, 0.0), (0.0, _PI)),
)


def ik(p, arm: str = 'right', q_prev=None, model=None, tol_m: float = 1e-9,
       tol_rad: float = 1e-9) -> IkResult:
    """Closed-form inverse kinematics of `arm`, every solution, one chosen per point.

    p: (..., 3) pen-tip targets [m], frame torso.
    q_prev: (3,) or (..., 3) joint angles [rad] to stay close to (default: pose 'home').
    Among the solutions within the joint limits (+- tol_rad, then clipped), the one nearest
    q_prev (Euclidean in joint space) is chosen. Targets within tol_m outside the reachable
    shell are projected onto it. Never raises for bad points: see IkResult.ok / .reason.
    Raises ValueError only for a malformed call (shapes, arm name).
    """
    c = chain(arm, model)
    p = _as_points(p, 'p')
    lead = p.shape[:-1]
    n = int(np.prod(lead, dtype=np.int64))
    flat = p.reshape(n, 3)
    if q_prev is None:
        ref = None                 # the home pose, as scalars: cheapest for the solver
    else:
        qp = _as_points(q_prev, 'q_prev')
        try:
            ref = np.broadcast_to(qp, lead + (3,)).reshape(n, 3)
        except ValueError:
            raise ValueError(f'q_prev of shape {qp.shape} does not broadcast to the targets '
                             f'{lead + (3,)}') from None

    # Solver layout: joint-major (3, n) and (4, 3, n), so every per-joint array is
    # contiguous; the result exposes (n, 3) / (n, 4, 3) views of them.
    q = np.empty((3, n))
    ok = np.empty(n, dtype=bool)
    reason = np.empty(n, dtype=np.int8)
    sols = np.empty((4, 3, n))
    sols_ok = np.empty((4, n), dtype=bool)
    branch = np.empty(n, dtype=np.int8)
    for start in range(0, n, _BLOCK):
        stop = min(start + _BLOCK, n)
        _ik_block(c, flat[start:stop], None if ref is None else ref[start:stop], tol_m,
                  tol_rad, q[:, start:stop],
                  ok[start:stop], reason[start:stop], sols[:, :, start:stop],
                  sols_ok[:, start:stop], branch[start:stop])
    return IkResult(q=q.T.reshape(lead + (3,)), ok=ok.reshape(lead),
                    reason=reason.reshape(lead),
                    solutions=np.moveaxis(sols, 2, 0).reshape(lead + (4, 3)),
                    solutions_ok=sols_ok.T.reshape(lead + (4,)), branch=branch.reshape(lead))


def _ik_block(c: ArmChain, p, ref, tol_m, tol_rad, q_out, ok_out, reason_out, sols_out,
              sols_ok_out, branch_out):
    """IK of one block of points, written into the out arrays (see README, "Derivation")."""
    px = p[:, 0] - c.shoulder_m[0]
    py = p[:, 1] - c.shoulder_m[1]
    pz = p[:, 2] - c.shoulder_m[2]
    refs, ref_finite = _block_refs(c, ref)
    r2, finite, all_finite = _sanitise_block(c, px, py, pz, refs, ref_finite)
    c3, t3, hs, rho, too_far, too_close = _elbow(c, r2, tol_m)
    xy2, w, axis_hole = _upper_arm_projection(c, px, py, pz, r2, c3, t3, hs, rho, tol_m)
    thetas = _candidate_angles(c, px, py, pz, xy2, w, hs, rho, t3, refs)

    geometric = ~(too_far | too_close | axis_hole)
    if not all_finite:
        geometric &= finite
    per_joint = _wrap_and_clip(c, thetas, refs, tol_rad, sols_out)
    best = _choose_nearest(geometric, per_joint, refs, sols_out, q_out, sols_ok_out)
    solved = best >= 0
    ok_out[:] = solved
    branch_out[:] = best

    reason = np.where(solved, IkReason.OK, IkReason.JOINT_LIMITS).astype(np.int8)
    reason[axis_hole] = IkReason.SHOULDER_AXIS
    reason[too_close] = IkReason.TOO_CLOSE
    reason[too_far] = IkReason.TOO_FAR
    if not all_finite:
        reason[~finite] = IkReason.NOT_FINITE
        for j in range(3):
            sols_out[:, j, ~finite] = np.broadcast_to(refs[j], (px.shape[0],))[~finite]
    reason_out[:] = reason


def _block_refs(c: ArmChain, ref):
    """Reference pose per joint -> (refs, ref_finite): refs[j] the home scalar (ref None) or
    an own (m,) column clipped to the limits +- 2 pi; ref_finite True or (m,) bool."""
    if ref is None:
        return [float(v) for v in c.home_rad], True
    refs = [np.array(ref[:, j], dtype=float) for j in range(3)]
    ref_finite = np.isfinite(refs[0]) & np.isfinite(refs[1]) & np.isfinite(refs[2])
    for j in range(3):          # absurd (finite) references must not overflow distances
        np.clip(refs[j], c.limits_rad[j, 0] - TWO_PI, c.limits_rad[j, 1] + TWO_PI,
                out=refs[j])
    return refs, ref_finite


def _sanitise_block(c: ArmChain, px, py, pz, refs, ref_finite):
    """(m,) shoulder-relative target -> (r2 = |p|^2, finite mask, all finite?); replaces bad
    targets (in px, py, pz, r2) and non-finite references (in refs) in place."""
    l0, l1 = c.l0_m, c.l1_m
    # Non-finite targets (or references) are replaced by a harmless point, flagged, and
    # never reach a sqrt/arccos, so no numpy warning can escape. A finite target so far
    # away that |p|^2 overflows is replaced by a point beyond reach (TOO_FAR).
    with np.errstate(over='ignore'):
        r2 = px * px + py * py + pz * pz
    finite = np.isfinite(r2) & ref_finite
    all_finite = bool(finite.all())
    if not all_finite:
        huge = ~np.isfinite(r2) & np.isfinite(px) & np.isfinite(py) & np.isfinite(pz)
        finite |= huge & ref_finite
        px[huge], py[huge], pz[huge] = 2.0 * (l0 + l1), 0.0, 0.0
        r2[huge] = (2.0 * (l0 + l1)) ** 2
        bad = ~finite
        px[bad], py[bad], pz[bad] = l0 + l1, 0.0, 0.0
        r2[bad] = (l0 + l1) ** 2
        if ref_finite is not True:          # own reference columns
            for j in range(3):
                refs[j][~ref_finite] = c.home_rad[j]
    return r2, finite, all_finite


def _elbow(c: ArmChain, r2, tol_m):
    """(m,) r2 -> (c3 = cos q3 clipped to [-1, 1], t3 = |q3|, hs = |h|, rho, too_far,
    too_close), the elbow from the law of cosines on the shoulder-elbow-tip triangle."""
    l0, l1 = c.l0_m, c.l1_m
    two_l0l1 = 2.0 * l0 * l1
    c3 = (r2 - (l0 * l0 + l1 * l1)) * (1.0 / two_l0l1)
    c3_max = ((c.reach_max_m + tol_m) ** 2 - l0 * l0 - l1 * l1) / two_l0l1
    c3_min = (max(c.reach_min_m - tol_m, 0.0) ** 2 - l0 * l0 - l1 * l1) / two_l0l1
    too_far = c3 > c3_max
    too_close = c3 < c3_min
    np.clip(c3, -1.0, 1.0, out=c3)
    t3 = np.arccos(c3)                               # elbow magnitude, [0, pi]
    hs = l1 * np.sqrt((1.0 - c3) * (1.0 + c3))       # |h| = l1 |sin q3|
    rho = l0 + l1 * c3
    return c3, t3, hs, rho, too_far, too_close


def _upper_arm_projection(c: ArmChain, px, py, pz, r2, c3, t3, hs, rho, tol_m):
    """-> (xy2 = px^2 + py^2, w = |rho cos q2|, axis_hole mask), all (m,); snaps cone points
    at the poles onto the sphere, updating c3, t3, hs and rho there in place."""
    # Projection of the upper arm on the shoulder xy-plane: w = |rho cos q2|, from
    # w^2 = xy^2 - h^2 = rho^2 - z^2 (equal in exact arithmetic). The form with the smaller
    # terms is the accurate one: rho^2 - z^2 near the shoulder-lateral axis (rho^2 + z^2 <
    # r^2), xy^2 - h^2 near the shoulder-frontal axis. Negative = inside the cone about the
    # frontal axis that the arm cannot reach.
    l0, l1 = c.l0_m, c.l1_m
    xy2 = px * px + py * py
    rho2, pz2 = rho * rho, pz * pz
    use_rho = rho2 + pz2 < r2
    w2 = np.where(use_rho, rho2 - pz2, xy2 - hs * hs)
    # |z| > |rho| + tol resp. |xy| < |h| - tol, to first order in tol
    axis_hole = w2 < (-2.0 * tol_m) * np.where(use_rho, np.abs(rho), hs)
    if axis_hole.any():
        # Near the outer (inner) sphere the cone shrinks to the pole, which is reachable
        # with the arm stretched (folded): snap those points onto the sphere.
        idx = np.flatnonzero(axis_hole)
        r = np.sqrt(r2[idx])
        snap_out = idx[c.reach_max_m - r <= tol_m]
        snap_in = idx[r - c.reach_min_m <= tol_m]
        for snap, c3_snap in ((snap_out, 1.0), (snap_in, -1.0)):
            c3[snap], hs[snap], rho[snap] = c3_snap, 0.0, l0 + l1 * c3_snap
            t3[snap] = math.acos(c3_snap)
            w2[snap] = xy2[snap]
            axis_hole[snap] = False
    return xy2, np.sqrt(np.maximum(w2, 0.0)), axis_hole


def _candidate_angles(c: ArmChain, px, py, pz, xy2, w, hs, rho, t3, refs):
    """-> (theta1, theta2, theta3): per joint the raw angles of the four branches in
    BRANCHES order, (m,) each, free joints at singular points taken from the reference."""
    psi = np.arctan2(py, px)
    alpha = np.arctan2(hs, w)                        # [0, pi/2]
    beta = np.arctan2(pz, w)
    neg_rho = rho < 0.0
    if neg_rho.any():
        t2_reg = np.where(neg_rho, beta + math.pi, beta)
        t2_flip = np.where(neg_rho, -beta, math.pi - beta)
    else:
        t2_reg, t2_flip = beta, math.pi - beta

    # Free joints at singular points: q1 when the target is on the shoulder-frontal axis,
    # q2 when the elbow folds the tip onto the shoulder-lateral axis (rho = 0). Take the
    # reference's angle, clipped to the limits.
    lim = c.limits_rad
    m = px.shape[0]
    free1 = xy2 < 1e-24
    free2 = np.abs(rho) < 1e-12
    theta1 = (psi - alpha, psi + alpha, psi - math.pi + alpha, psi + math.pi - alpha)
    theta2 = (t2_reg, t2_reg, t2_flip, t2_flip)
    theta3 = (-t3, t3, -t3, t3)
    if free1.any():                 # theta1 entries are distinct fresh arrays
        q1_free = np.clip(np.broadcast_to(refs[0], (m,))[free1], lim[0, 0], lim[0, 1])
        for t in theta1:
            t[free1] = q1_free
    if free2.any():                 # t2_reg and t2_flip are fresh arrays
        q2_free = np.clip(np.broadcast_to(refs[1], (m,))[free2], lim[1, 0], lim[1, 1])
        t2_reg[free2] = q2_free
        t2_flip[free2] = q2_free
    return theta1, theta2, theta3


def _wrap_and_clip(c: ArmChain, thetas, refs, tol_rad, sols_out):
    """Fills sols_out (4, 3, m) with the wrapped, clipped candidates -> per_joint[j][k] =
    (clipped angle, within the limits +- tol_rad, squared distance to the reference)."""
    lim = c.limits_rad
    center = lim.mean(axis=1)
    # Wrap, limit-check and clip each distinct candidate angle once: q1 differs in all four
    # branches, q2 only between regular and flipped, q3 only between the elbow signs.
    theta1, theta2, theta3 = thetas
    distinct = ((theta1, (0, 1, 2, 3)), (theta2, (0, 0, 2, 2)), (theta3, (0, 1, 0, 1)))
    per_joint = []
    for j, (joint_thetas, use) in enumerate(distinct):
        lo, hi = lim[j]
        done = {}
        for k in range(4):
            if use[k] in done:
                continue
            theta = joint_thetas[k]
            rlo, rhi = _RAW_RANGES[j][k]
            if not (rlo >= center[j] - math.pi and rhi <= center[j] + math.pi):
                theta = theta - center[j]
                theta -= TWO_PI * np.rint(theta * (1.0 / TWO_PI))
                theta += center[j]
            inside = theta >= lo - tol_rad
            inside &= theta <= hi + tol_rad
            clipped = sols_out[k, j]
            np.minimum(np.maximum(theta, lo, out=clipped), hi, out=clipped)
            diff = clipped - refs[j]
            done[use[k]] = (clipped, inside, diff * diff)
        per_joint.append([done[use[k]] for k in range(4)])
    # the shared angles into the slots of the branches that reuse them
    sols_out[1, 1] = sols_out[0, 1]
    sols_out[3, 1] = sols_out[2, 1]
    sols_out[2, 2] = sols_out[0, 2]
    sols_out[3, 2] = sols_out[1, 2]
    return per_joint


def _choose_nearest(geometric, per_joint, refs, sols_out, q_out, sols_ok_out):
    """Fills sols_ok_out (4, m) and q_out (3, m) with the valid solution nearest the
    reference (else the reference) -> (m,) int8 chosen branch, -1 where none is valid."""
    m = geometric.shape[0]
    best_score = np.full(m, np.inf)
    best = np.full(m, -1, dtype=np.int8)
    for j in range(3):
        q_out[j] = refs[j]
    for k in range(4):
        (_, in1, d1), (_, in2, d2), (_, in3, d3) = (per_joint[j][k] for j in range(3))
        valid = geometric & in1
        valid &= in2
        valid &= in3
        sols_ok_out[k] = valid
        dist = d1 + d2
        dist += d3
        better = valid & (dist < best_score)
        np.copyto(best_score, dist, where=better)
        best[better] = k
        for j in range(3):
            np.copyto(q_out[j], sols_out[k, j], where=better)
    return best
