"""A photo and a face box -> the line art of the sitter: what Betty draws.

Pipeline (every number below is a field of `PortraitConfig`, set by `detail`):
1. landmarks: dlib's 68 points of the face (`landmarks.locate`);
2. framing: a square around the head, from the landmarks (the face's width w sets the
   scale): `frame_side` x w wide, top `frame_top` x w above the brows, so hair, ears, neck
   and the shoulder line are in; out-of-photo parts count as background; resized to
   `size_px`;
3. subject: GrabCut (OpenCV) on the frame, seeded from the landmarks: the face hull, a
   band above the brows and a patch below the chin are sure foreground, a head ellipse
   and a neck-and-shoulders shape probable foreground, the frame's top and side borders
   outside them and any part outside the photo sure background; the result is kept to
   the component that holds the face, holes filled, smoothed, and bounded by a generous
   envelope of head and shoulders;
4. lines: the flow-based DoG (`fdog`, Kang et al. 2007) of the contrast-normalised grey,
   kept inside the subject (plus a 2 px rim so that the silhouette line survives); pieces
   shorter than `min_line_px` dropped. The pieces that touch the face keep their width (the
   planner fills lines wider than the pen: a dark brow, the shadowed side of the nose are
   wide lines) where the photo is dark (`weight_dark` x the skin's grey), the others are
   thinned to centre lines, hairline: a line's weight follows the photo's tone, so a
   blonde's brow stays light. Then pieces are dropped
   until the estimated drawing time fits `line_budget_s`: the face's own lines first,
   longest first, within `face_share` of it, then the longest of the rest;
5. features from the landmarks, drawn as smooth curves (Catmull-Rom through the points),
   listed in `features`: each eye an iris (radius `iris_frac` x eye width, clipped by the
   lids, centred on the darkest part of the eye) and a pupil, drawn clean (FDoG lines inside
   the eye between the lids are dropped), and its lids wherever the photo's own lash line
   and shading (FDoG) miss them; the lips their outer outline and the
   mouth line (both inner lines when the mouth is open), replacing FDoG's lines there
   (which merge into loops with the nose and chin); the nostrils; brows and jaw wherever
   no FDoG line runs near the landmark curve; the head's outline (`outline`: the subject
   mask's silhouette above the mouth, hair and ears, wherever no line runs near it). So
   the features are always there;
6. accents (`accents`): the face's darkest spots, where an artist lays solid black (the
   lash line, the pupil's surround, a nostril, the gap between lips and teeth, the corner
   of a smile): near the eyes and brows, the nose and the mouth, inside the face's hull,
   where XDoG's sharpened grey (Winnemoeller 2012: (1 + `accent_sharpen`) G(sigma) -
   `accent_sharpen` G(1.6 sigma), sigma `accent_sigma_px`) falls below `accent_eps`,
   opened by `accent_open_px` so specks go; patches larger than `accent_max_area` of that
   zone are shading, not accents, and are left out. Filled solid by the planner, the
   largest first within `accent_budget_s`;
7. tone (`style='sketch'` only): the dark masses of the head off the face (hair, a hat),
   darker than `hatch_levels` fractions of the skin's median grey, are hatched at 45 deg in
   bands that never overlap (each darker band twice as dense), each patch one back-and-forth
   stroke (`zigzag`); the lines inside the masses give way to it; the longest patches first
   within `hatch_budget_s` (or what `time_cap_s` leaves after the lines, if less); a tone
   that does not fit is hatched twice as sparse, up to twice, before patches are dropped;
8. the time cap: whatever the budgets left, the whole drawing's estimate stays within
   `time_cap_s`: the pieces holding a feature curve or the outline always, then those on
   the face, longest first, within `face_share` of it, then the longest of the rest.
Output: `Portrait` with the line art ((size_px, size_px) uint8, 255 = ink: the mono8 of
/betty/face_edges), the subject mask, the landmarks in line-art pixels and the frame in
photo pixels. Nothing here imports rclpy.
"""
from __future__ import annotations

import dataclasses
import time

import cv2
import numpy as np
from skimage.morphology import skeletonize

from betty_vision import face as _face
from betty_vision import fdog
from betty_vision import landmarks as lm
from betty_vision import planner

STYLES = ('lines', 'sketch', 'dots')
GRABCUT_SEED = 0x5EED
DETAILS = ('low', 'medium', 'high')


@dataclasses.dataclass(frozen=True)
class PortraitConfig:
    style: str = 'lines'             # 'lines', 'sketch' (lines + hatching), 'dots' (lines)
    detail: str = 'medium'
    size_px: int = 320               # side of the line art [px]
    frame_side: float = 1.7          # frame side / face width
    frame_top: float = 0.7           # frame top above the brows / face width
    grabcut_px: int = 160            # GrabCut runs at this side [px]
    grabcut_context: float = 1.4     # ... on this multiple of the frame around it
    grabcut_iterations: int = 4
    fdog_tau: float = 0.5            # FDoG line threshold (lower: fewer lines)
    weight_dark: float = 0.65        # a face line keeps its width where the photo's grey is
    #                                  below this x the skin's median grey (else: centre line)
    fdog_sigma_c_px: float = 1.0
    fdog_sigma_m_px: float = 3.0
    min_line_px: int = 14            # FDoG pieces with fewer pixels are dropped
    iris_frac: float = 0.21          # iris radius / eye width
    pupil_frac: float = 0.45         # pupil radius / iris radius
    hatch_levels: tuple = (0.62, 0.38)   # hatch where grey < level x skin median grey
    hatch_spacing_px: float = 4.0
    hatch_min_px: float = 4.0        # shorter hatch lines are dropped [px]
    # drawing-time budget of the FDoG lines (the features are always drawn): the smallest
    # pieces go first until the estimate fits. Estimate per piece: a pen lift and travel
    # (`lift_cost_s`) per stroke it is drawn in, plus its pen path at `pen_speed_mm_s`
    # (corners included)
    line_budget_s: float = 58.0
    face_share: float = 0.7          # share of line_budget_s the face's own lines come first in
    hatch_budget_s: float = 30.0     # the same for the hatching of 'sketch' (longest first)
    lift_cost_s: float = 0.36        # fitted to betty_kinematics.trajectory's timing on the
    pen_speed_mm_s: float = 36.0     # bench portraits (blended lifts, time-optimal speeds,
    #                                  filled lines, 5 configurations): up to 10 % short
    time_cap_s: float = 80.0         # the whole drawing's estimate (under 90 s of robot time)
    sheet_mm: float = 120.0          # side of the drawing area the art is mapped onto [mm]
    pen_width_mm: float = 0.5        # the pen's line width (lines wider are filled) [mm]
    features: tuple = ('eyes', 'lips', 'nostrils', 'brows', 'jaw', 'outline')  # always drawn
    accents: bool = True             # the face's darkest spots filled solid (step 6)
    accent_sigma_px: float = 0.8     # XDoG centre scale [px]
    accent_sharpen: float = 20.0     # XDoG sharpening p
    accent_eps: float = 0.3          # accent where the sharpened grey (0..1) is below this
    accent_open_px: int = 2          # opening radius: smaller specks are dropped [px]
    accent_max_area: float = 0.05    # largest accent / area of the accent zone
    accent_budget_s: float = 12.0    # drawing time of the accents (largest first)

    def __post_init__(self):
        if self.style not in STYLES:
            raise ValueError(f'style must be one of {STYLES}, got {self.style!r}')
        if self.detail not in DETAILS:
            raise ValueError(f'detail must be one of {DETAILS}, got {self.detail!r}')
        size = self.size_px
        if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or \
                not 64 <= size <= 2048:
            raise ValueError(f'size_px must be an integer in [64, 2048], got {size!r}')
        for name in ('frame_side', 'fdog_sigma_c_px', 'fdog_sigma_m_px', 'iris_frac',
                     'hatch_spacing_px', 'accent_sigma_px', 'accent_max_area',
                     'pen_speed_mm_s'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        if not 0 < self.fdog_tau < 1:
            raise ValueError(f'fdog_tau must be in (0, 1), got {self.fdog_tau!r}')
        if not (np.isfinite(self.accent_sharpen) and self.accent_sharpen >= 0
                and np.isfinite(self.accent_eps) and np.isfinite(self.accent_budget_s)
                and self.accent_budget_s >= 0):
            raise ValueError('accent_sharpen and accent_budget_s must be finite and >= 0, '
                             'accent_eps finite')
        if isinstance(self.accent_open_px, bool) or not isinstance(
                self.accent_open_px, (int, np.integer)) or not 0 <= self.accent_open_px <= 8:
            raise ValueError(f'accent_open_px must be an integer in [0, 8], '
                             f'got {self.accent_open_px!r}')
        for name in ('weight_dark', 'lift_cost_s'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
        if self.min_line_px < 0 or self.hatch_min_px < 0:
            raise ValueError('min_line_px and hatch_min_px must be >= 0')
        if not all(0 < v < 1.5 for v in self.hatch_levels):
            raise ValueError(f'hatch_levels must lie in (0, 1.5), got {self.hatch_levels!r}')


# detail -> the fields it sets (a user's explicit fields win, see `config_for`)
DETAIL_PRESETS = {
    'low': {'size_px': 256, 'fdog_tau': 0.35, 'fdog_sigma_c_px': 1.2, 'min_line_px': 24,
            'hatch_levels': (0.55,), 'hatch_spacing_px': 4.0, 'line_budget_s': 30.0,
            'accent_budget_s': 6.0},
    'medium': {'size_px': 320, 'fdog_tau': 0.5, 'fdog_sigma_c_px': 1.0, 'min_line_px': 14,
               'hatch_levels': (0.62, 0.38), 'hatch_spacing_px': 4.0, 'line_budget_s': 58.0,
               'accent_budget_s': 12.0},
    'high': {'size_px': 400, 'fdog_tau': 0.65, 'fdog_sigma_c_px': 1.0, 'min_line_px': 10,
             'hatch_levels': (0.7, 0.45, 0.3), 'hatch_spacing_px': 4.0, 'line_budget_s': 80.0,
             'accent_budget_s': 16.0},
}


def config_for(style: str = 'lines', detail: str = 'medium', **fields) -> PortraitConfig:
    """The config of a style and detail level; `fields` override single values."""
    if detail not in DETAIL_PRESETS:
        raise ValueError(f'detail must be one of {DETAILS}, got {detail!r}')
    preset = dict(DETAIL_PRESETS[detail])
    if style == 'sketch':          # the tone shares the drawing time with the lines
        preset['hatch_budget_s'] = 0.4 * preset['line_budget_s']
        preset['line_budget_s'] *= 0.7
    return PortraitConfig(style=style, detail=detail, **{**preset, **fields})


@dataclasses.dataclass
class Portrait:
    line_art: np.ndarray        # (N, N) uint8, 255 = ink
    subject: np.ndarray         # (N, N) bool, the sitter
    points: np.ndarray          # (68, 2) landmarks in line-art pixels (x, y)
    frame: tuple                # (x0, y0, side) of the line art in photo pixels
    layers: dict                # name -> (N, N) bool: 'fdog', 'features', 'hatching'
    timings_s: dict

    @property
    def scale(self) -> float:
        """Line-art pixels per photo pixel."""
        return self.line_art.shape[0] / self.frame[2]

    def to_photo(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) line-art pixels (x, y) -> photo pixels."""
        return np.asarray(xy, float) / self.scale + np.array(self.frame[:2], float)


# -- framing -----------------------------------------------------------------------------
def frame_of(points: np.ndarray, config: PortraitConfig = PortraitConfig()) -> tuple:
    """(68, 2) photo landmarks -> (x0, y0, side) of the square frame [photo px]."""
    w = max(lm.face_width(points), 1.0)
    cx = 0.5 * (points[lm.JAW, 0].min() + points[lm.JAW, 0].max())
    brow_y = min(points[lm.BROW_R, 1].min(), points[lm.BROW_L, 1].min())
    side = config.frame_side * w
    return (cx - 0.5 * side, brow_y - config.frame_top * w, side)


def crop_frame(image: np.ndarray, frame: tuple, size_px: int) -> tuple:
    """Photo (grey or BGR) and a frame -> ((N, N[, 3]) uint8 crop, (N, N) bool inside-photo).

    Parts of the frame outside the photo are filled with the photo's border colour
    (replicated) and flagged False in the second array.
    """
    x0, y0, side = frame
    scale = size_px / side
    m = np.array([[scale, 0, -x0 * scale], [0, scale, -y0 * scale]], dtype=np.float64)
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    crop = cv2.warpAffine(image, m, (size_px, size_px), flags=interp,
                          borderMode=cv2.BORDER_REPLICATE)
    inside = cv2.warpAffine(np.full(image.shape[:2], 255, np.uint8), m, (size_px, size_px),
                            flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                            borderValue=0) > 0
    return crop, inside


def face_hull(points: np.ndarray, size: int) -> np.ndarray:
    """(68, 2) landmarks in frame pixels -> (size, size) bool: their convex hull, filled."""
    hull = np.zeros((size, size), np.uint8)
    cv2.fillConvexPoly(hull, np.round(cv2.convexHull(points.astype(np.float32))).astype(
        np.int32).reshape(-1, 2), 1)
    return hull > 0


# -- subject mask ----------------------------------------------------------------------------
def _head_shapes(points: np.ndarray, size: int) -> dict:
    """Seed shapes in frame pixels: face hull, head ellipse, neck and shoulders."""
    w = lm.face_width(points)
    hull = cv2.convexHull(points.astype(np.float32)).reshape(-1, 2)
    brow_y = min(points[lm.BROW_R, 1].min(), points[lm.BROW_L, 1].min())
    chin = points[8]
    cx = 0.5 * (points[0, 0] + points[16, 0])
    # the head with its hair: from ~0.65 w above the brows to the chin, ears included
    head = ((float(cx), float(0.5 * (brow_y + chin[1]) - 0.25 * w)),
            (float(1.5 * w), float(1.8 * w)), 0.0)
    neck_top = chin[1] - 0.15 * w
    neck = np.array([[chin[0] - 0.3 * w, neck_top], [chin[0] + 0.3 * w, neck_top],
                     [chin[0] + 0.34 * w, chin[1] + 0.35 * w],
                     [chin[0] - 0.34 * w, chin[1] + 0.35 * w]])
    sh_top = chin[1] + 0.3 * w
    shoulders = np.array([[chin[0] - 0.45 * w, sh_top], [chin[0] + 0.45 * w, sh_top],
                          [chin[0] + 1.3 * w, size + 1.0], [chin[0] - 1.3 * w, size + 1.0]])
    # just below the chin, centred: the neck and the top of the chest, the sitter's for sure
    chest = np.array([[chin[0] - 0.18 * w, chin[1] + 0.12 * w], [chin[0] + 0.18 * w,
                      chin[1] + 0.12 * w], [chin[0] + 0.25 * w, chin[1] + 0.6 * w],
                      [chin[0] - 0.25 * w, chin[1] + 0.6 * w]])
    # above the brows: the forehead and the hairline, skin or hair but the sitter's for sure
    bx0, bx1 = points[17, 0], points[26, 0]
    crown = np.array([[bx0, brow_y - 0.1 * w], [bx1, brow_y - 0.1 * w],
                      [bx1 - 0.15 * w, brow_y - 0.55 * w], [bx0 + 0.15 * w, brow_y - 0.55 * w]])
    return {'hull': hull, 'head': head, 'neck': neck, 'shoulders': shoulders, 'chest': chest,
            'crown': crown, 'w': w}


def _fill(size, draw) -> np.ndarray:
    """A (size, size) bool mask of what `draw(canvas)` paints on a blank uint8 canvas."""
    canvas = np.zeros((size, size), np.uint8)
    draw(canvas)
    return canvas > 0


def subject_mask(photo_bgr: np.ndarray, points: np.ndarray, frame: tuple, size: int,
                 config: PortraitConfig = PortraitConfig()) -> np.ndarray:
    """BGR photo, (68, 2) photo landmarks, the portrait's frame -> (size, size) bool mask.

    GrabCut runs on a context `grabcut_context` times the frame's side around it, so that
    its background seeds at the borders lie beyond hair that reaches the frame's edge.
    """
    g = config.grabcut_px
    x0, y0, side = frame
    c = config.grabcut_context
    context = (x0 - 0.5 * (c - 1) * side, y0 - 0.5 * (c - 1) * side, c * side)
    small, small_inside = crop_frame(photo_bgr, context, g)
    k = g / context[2]
    s = _head_shapes((points - np.array(context[:2])) * k, g)
    (hc, (ha, hb), _) = s['head']
    hull = _fill(g, lambda c: cv2.fillConvexPoly(c, np.round(s['hull']).astype(np.int32), 1))
    face_core = cv2.erode(hull.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=2) > 0
    chest = _fill(g, lambda c: cv2.fillConvexPoly(
        c, np.round(s['chest']).astype(np.int32), 1))
    crown = _fill(g, lambda c: cv2.fillConvexPoly(
        c, np.round(s['crown']).astype(np.int32), 1))
    face_core |= (chest | crown) & small_inside
    head = _fill(g, lambda c: cv2.ellipse(c, s['head'], 1, -1))
    big_head = _fill(g, lambda c: cv2.ellipse(
        c, (hc, (1.3 * ha, 1.2 * hb), 0.0), 1, -1))
    body = _fill(g, lambda c: (
        cv2.fillConvexPoly(c, np.round(s['neck']).astype(np.int32), 1),
        cv2.fillConvexPoly(c, np.round(s['shoulders']).astype(np.int32), 1)))
    envelope = big_head | body
    # the background is learnt from where a portrait's background is: the top and side
    # borders and the upper corners beside the head; everything else may be the sitter
    mask = np.full((g, g), cv2.GC_PR_FGD, np.uint8)
    border = max(2, g // 25)
    edge = np.zeros((g, g), bool)
    edge[:border, :] = edge[:, :border] = edge[:, -border:] = True
    mask[~(head | body)] = cv2.GC_PR_BGD
    mask[(edge & ~head) | ~envelope | ~small_inside] = cv2.GC_BGD
    mask[face_core] = cv2.GC_FGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    try:
        # GrabCut seeds its colour models with k-means from OpenCV's global random number
        # generator: seeded here, the same photo always gives the same portrait
        cv2.setRNGSeed(GRABCUT_SEED)
        cv2.grabCut(small, mask, None, bgd, fgd, config.grabcut_iterations,
                    cv2.GC_INIT_WITH_MASK)
        fg = (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)
    except cv2.error:                  # a flat frame: GrabCut cannot model two colours
        fg = head | body
    fg &= envelope & small_inside
    fg |= face_core
    fg = _largest_with(fg, face_core)
    radius = max(1, g // 60)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    fg = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_CLOSE, kernel) > 0
    fg = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_OPEN, kernel) > 0
    fg = _fill_holes(fg | face_core)
    # context pixels -> frame pixels: p_ctx = (p_frame * side / size + frame0 - ctx0) * k
    a = side / size * k
    m = np.array([[a, 0.0, (x0 - context[0]) * k],
                  [0.0, a, (y0 - context[1]) * k]])
    big = cv2.warpAffine(fg.astype(np.uint8) * 255, m, (size, size),
                         flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return big >= 128


def _largest_with(mask: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """The 8-connected components of mask that touch seed."""
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    keep = np.unique(labels[seed & mask])
    keep = keep[keep > 0]
    return np.isin(labels, keep)


def _fill_holes(mask: np.ndarray) -> np.ndarray:
    padded = np.pad(mask.astype(np.uint8), 1)
    flood = padded.copy()
    cv2.floodFill(flood, None, (0, 0), 1)
    holes = flood[1:-1, 1:-1] == 0
    return mask | holes


# -- curves ------------------------------------------------------------------------------------
def catmull_rom(points: np.ndarray, closed: bool = False, samples: int = 8) -> np.ndarray:
    """(K, 2) control points -> (M, 2) a smooth curve through all of them (centripetal-free,
    uniform Catmull-Rom), `samples` per span; closed curves end where they start."""
    p = np.asarray(points, dtype=float)
    if len(p) < 3:
        return p
    ext = np.vstack([p[-1:], p, p[:2]]) if closed else np.vstack([2 * p[0] - p[1], p,
                                                                  2 * p[-1] - p[-2]])
    spans = len(p) if closed else len(p) - 1
    t = np.linspace(0, 1, samples, endpoint=False)[:, None]
    out = []
    for i in range(spans):
        p0, p1, p2, p3 = ext[i], ext[i + 1], ext[i + 2], ext[i + 3]
        out.append(0.5 * (2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t ** 2
                          + (-p0 + 3 * p1 - 3 * p2 + p3) * t ** 3))
    out.append(p[:1] if closed else p[-1:])
    return np.vstack(out)


def _poly(canvas, curve, closed=False):
    pts = np.round(curve).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(canvas, [pts], closed, 255, 1, cv2.LINE_8)


def _eye_curves(points, idx):
    e = points[idx]
    upper = catmull_rom(e[[0, 1, 2, 3]])
    lower = catmull_rom(e[[3, 4, 5, 0]])
    return upper, lower


def _iris(gray, points, idx, frac):
    """Centre and radius of the iris of one eye [frame px]."""
    e = points[idx]
    width = float(np.linalg.norm(e[3] - e[0]))
    radius = max(1.5, frac * width)
    poly = np.round(e).astype(np.int32)
    region = np.zeros(gray.shape, np.uint8)
    cv2.fillConvexPoly(region, poly, 1)
    ys, xs = np.nonzero(region)
    centre = e.mean(axis=0)
    if len(xs) >= 4:
        vals = gray[ys, xs].astype(float)
        dark = vals <= np.percentile(vals, 30)
        if dark.any():
            c = np.array([xs[dark].mean(), ys[dark].mean()])
            # stay on the eye's axis band: the iris centre moves along the eye, not off it
            lim = 0.5 * width - 0.5 * radius
            axis = (e[3] - e[0]) / max(width, 1e-6)
            along = float(np.clip(np.dot(c - centre, axis), -lim, lim))
            centre = centre + along * axis
    return centre, radius


def feature_regions(points: np.ndarray, size: int, features=('eyes', 'lips')) -> np.ndarray:
    """(68, 2) frame landmarks -> (N, N) bool: where the landmark curves replace the FDoG
    lines. The lips, grown by ~1 % of the face width (FDoG's mouth lines merge into loops
    with the nose and chin shading); the inside of each eye between its lids, shrunk by a
    pixel, so that the iris and pupil are drawn clean while the photo's own lash line and
    shading along the lids stay (FDoG's dark band there swallows the iris otherwise)."""
    w = lm.face_width(points)
    lips = np.zeros((size, size), np.uint8)
    if 'lips' in features:
        outer = catmull_rom(points[lm.LIPS_OUTER], closed=True)
        cv2.fillPoly(lips, [np.round(outer).astype(np.int32)], 1)
    grow = max(1, int(round(0.012 * w)))
    replaced = cv2.dilate(lips, np.ones((2 * grow + 1, 2 * grow + 1), np.uint8)) > 0
    eyes = np.zeros((size, size), np.uint8)
    for idx in (lm.EYE_R, lm.EYE_L) if 'eyes' in features else ():
        upper, lower = _eye_curves(points, idx)
        cv2.fillPoly(eyes, [np.round(np.vstack([upper, lower[1:]])).astype(np.int32)], 1)
    return replaced | (cv2.erode(eyes, np.ones((3, 3), np.uint8)) > 0)


def feature_layer(gray: np.ndarray, points: np.ndarray, fdog_lines: np.ndarray,
                  config: PortraitConfig = PortraitConfig()) -> np.ndarray:
    """Frame grey (N, N) uint8, (68, 2) frame landmarks and the FDoG lines that will be
    drawn -> (N, N) bool: the feature curves (see the module docstring, step 5)."""
    size = gray.shape[0]
    w = lm.face_width(points)
    canvas = np.zeros((size, size), np.uint8)
    smooth = cv2.GaussianBlur(gray, (0, 0), 1.0)
    want = set(config.features)
    near = cv2.distanceTransform((~fdog_lines).astype(np.uint8), cv2.DIST_L2, 3)
    far_from_lines = np.where(near > 0.02 * w, 255, 0).astype(np.uint8)
    for idx in (lm.EYE_R, lm.EYE_L) if 'eyes' in want else ():
        # the photo's own lash line and shading where FDoG found them, the lids where not
        upper, lower = _eye_curves(points, idx)
        lids = np.zeros((size, size), np.uint8)
        _poly(lids, upper)
        _poly(lids, lower)
        canvas |= lids & far_from_lines
        centre, radius = _iris(smooth, points, idx, config.iris_frac)
        eye = np.zeros((size, size), np.uint8)
        cv2.fillPoly(eye, [np.round(np.vstack([upper, lower[1:]])).astype(np.int32)], 1)
        ring = np.zeros((size, size), np.uint8)
        cv2.circle(ring, tuple(int(v) for v in np.round(centre)), int(round(radius)), 255, 1)
        canvas |= ring & (eye * 255)
        # the pupil: a dark disc (the planner fills it, `planner.bands`)
        cv2.circle(canvas, tuple(int(v) for v in np.round(centre)),
                   max(1, int(round(config.pupil_frac * radius))), 255, -1)
    if 'lips' in want:
        _poly(canvas, catmull_rom(points[lm.LIPS_OUTER], closed=True), closed=True)
        inner = points[lm.LIPS_INNER]
        _poly(canvas, catmull_rom(inner[[0, 1, 2, 3, 4]]))
        gap = np.mean(np.linalg.norm(inner[[1, 2, 3]] - inner[[7, 6, 5]], axis=1))
        if gap > 0.03 * w:
            _poly(canvas, catmull_rom(inner[[4, 5, 6, 7, 0]]))
    if 'nostrils' in want:
        _poly(canvas, catmull_rom(points[lm.NOSTRILS]))
    # brows and jaw: the photo's own lines where it has them (a dark brow is a band FDoG
    # draws well), the landmark curve wherever no line runs near it
    fills = {'brows': ((lm.BROW_R, 0.035), (lm.BROW_L, 0.035)), 'jaw': ((lm.JAW[1:-1], 0.04),)}
    for idx, radius in (item for name in fills if name in want for item in fills[name]):
        curve = np.zeros((size, size), np.uint8)
        _poly(curve, catmull_rom(points[idx]))
        canvas |= np.where((curve > 0) & (near > radius * w), 255, 0).astype(np.uint8)
    return canvas > 0


def outline_layer(subject: np.ndarray, points: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """(N, N) subject mask, (68, 2) frame landmarks, the lines drawn so far -> (N, N) bool:
    the head's silhouette (hair and ears) above the mouth, smoothed, wherever no line runs
    near it. Blond hair on a light wall or dark curls on a dark coat leave FDoG little to
    find, yet the head's shape is half of a likeness."""
    size = subject.shape[0]
    w = lm.face_width(points)
    smooth = cv2.GaussianBlur(subject.astype(np.float32), (0, 0), max(1.0, 0.02 * w)) > 0.5
    contours, _ = cv2.findContours(smooth.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    canvas = np.zeros((size, size), np.uint8)
    for c in contours:
        cv2.polylines(canvas, [c], True, 255, 1)
    mouth_y = float(points[lm.LIPS_OUTER, 1].mean())
    band = np.zeros((size, size), bool)
    band[:max(0, int(mouth_y)), :] = True
    border = np.zeros((size, size), bool)
    border[2:-2, 2:-2] = True                       # not the frame's own edge
    near = cv2.distanceTransform((~lines).astype(np.uint8), cv2.DIST_L2, 3)
    return (canvas > 0) & band & border & (near > 0.03 * w)


# -- accents -------------------------------------------------------------------------------------
ACCENT_GROW = 0.05                # the accent zones' margin around the landmarks / face width
ACCENT_ZONES = (np.r_[lm.BROW_R, lm.EYE_R], np.r_[lm.BROW_L, lm.EYE_L],
                np.r_[lm.NOSE_BRIDGE, lm.NOSTRILS], np.r_[lm.LIPS_OUTER])


def accent_zone(points: np.ndarray, size: int) -> np.ndarray:
    """(68, 2) landmarks in frame pixels -> (size, size) bool: where accents may go, the
    hulls of each brow and eye, of the nose and of the mouth, grown by `ACCENT_GROW` face
    widths, inside the face's hull (not the cheeks and jaw, where dark specks are stubble
    or shading, nor past the face's edge, which a turned head's far eye lies close to)."""
    zone = np.zeros((size, size), np.uint8)
    for idx in ACCENT_ZONES:
        hull = cv2.convexHull(points[idx].astype(np.float32))
        cv2.fillConvexPoly(zone, np.round(hull).astype(np.int32).reshape(-1, 2), 1)
    r = max(1, int(round(ACCENT_GROW * lm.face_width(points))))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return (cv2.dilate(zone, kernel) > 0) & face_hull(points, size)


def accents(norm: np.ndarray, points: np.ndarray, config: PortraitConfig = PortraitConfig()
            ) -> np.ndarray:
    """Contrast-normalised frame grey (N, N) uint8 and the (68, 2) landmarks in its pixels
    -> (N, N) bool: the face's darkest spots (see the module docstring, step 6), before the
    budget."""
    face = accent_zone(points, norm.shape[0])
    g = norm.astype(np.float32) / 255.0
    sigma = config.accent_sigma_px
    sharp = ((1.0 + config.accent_sharpen) * cv2.GaussianBlur(g, (0, 0), sigma)
             - config.accent_sharpen * cv2.GaussianBlur(g, (0, 0), 1.6 * sigma))
    dark = ((sharp < config.accent_eps) & face).astype(np.uint8)
    r = config.accent_open_px
    if r > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        dark = cv2.morphologyEx(dark, cv2.MORPH_OPEN, kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] <= config.accent_max_area * max(int(face.sum()), 1)
    keep[0] = False
    return keep[labels]


# -- tone ----------------------------------------------------------------------------------------
def hatch_segments(region: np.ndarray, spacing_px: float, angle_rad: float,
                   min_px: float = 0.0, offset_px: float = 0.0) -> list:
    """(N, N) bool region -> [[(p, q), ...] per hatch line]: the parts of parallel lines at
    `angle_rad`, `spacing_px` apart (shifted by `offset_px` across them), that lie inside
    the region, each at least `min_px` long; p -> q runs along +direction."""
    size_y, size_x = region.shape
    d = np.array([np.cos(angle_rad), np.sin(angle_rad)])        # along the hatch lines
    n = np.array([-d[1], d[0]])                                 # across them
    half = 0.75 * max(size_x, size_y)
    t = np.arange(-half, half, 0.5)
    centre = np.array([size_x / 2.0, size_y / 2.0])
    lines = []
    for off in np.arange(-half + offset_px, half, spacing_px):
        line = centre + off * n + t[:, None] * d
        xi, yi = np.round(line[:, 0]).astype(int), np.round(line[:, 1]).astype(int)
        ok = (xi >= 0) & (xi < size_x) & (yi >= 0) & (yi < size_y)
        inside = np.zeros(len(line), bool)
        inside[ok] = region[yi[ok], xi[ok]]
        segments = []
        if inside.any():
            edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.view(np.int8), [0]])))
            for i, j in zip(edges[::2], edges[1::2]):
                if (j - 1 - i) * 0.5 >= max(min_px, 1.0):
                    segments.append((line[i], line[j - 1]))
        lines.append(segments)
    return lines


def zigzag(lines: list, region: np.ndarray, spacing_px: float) -> list:
    """Hatch segments per line (`hatch_segments`) -> polylines: each segment is joined to one
    on the next line, end to nearest end, when the link is short (<= 2.5 spacings) and runs
    inside the region, so that a hatched patch is one back-and-forth stroke, not one pen
    lift per line. -> [(M, 2) float arrays]."""
    grown = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    h, w = region.shape

    def inside(p, q):
        for f in (0.25, 0.5, 0.75):
            x, y = np.round(p + f * (q - p)).astype(int)
            if not (0 <= x < w and 0 <= y < h and grown[y, x]):
                return False
        return True

    done, open_chains = [], []          # chains whose last segment is on the previous line
    for segments in lines:
        taken, next_open = set(), []
        for chain in open_chains:
            end = chain[-1]
            best, best_d, flip = None, 2.5 * spacing_px, False
            for k, (p, q) in enumerate(segments):
                if k in taken:
                    continue
                for pt, fl in ((p, False), (q, True)):
                    dist = float(np.hypot(*(pt - end)))
                    if dist <= best_d and inside(end, pt):
                        best, best_d, flip = k, dist, fl
            if best is None:
                done.append(chain)
                continue
            taken.add(best)
            p, q = segments[best]
            chain.extend([q, p] if flip else [p, q])
            next_open.append(chain)
        for k, (p, q) in enumerate(segments):
            if k not in taken:
                next_open.append([p, q])
        open_chains = next_open
    done.extend(open_chains)
    return [np.array(c) for c in done]


def tone_regions(smooth: np.ndarray, subject: np.ndarray, points: np.ndarray,
                 skin_grey: float, config: PortraitConfig) -> list:
    """-> [(region, spacing_px, angle_rad)]: where a draughtsman lays tone: the
    dark masses of the head off the face, hair, a hat, a dark beard under the chin (darker than
    `hatch_levels` of the skin's median grey), in bands that do not overlap, the darkest at
    2 x `hatch_spacing_px` / 2 ** (levels - 1) and each lighter one at twice the spacing of
    the next darker. The face itself keeps its lines: shading hatched across it reads as
    dirt, not shadow, at this size."""
    size = smooth.shape[0]
    w = lm.face_width(points)
    hull = face_hull(points, size).astype(np.uint8)
    k = max(1, int(round(0.04 * w)))
    face = cv2.dilate(hull, np.ones((2 * k + 1, 2 * k + 1), np.uint8)) > 0
    chin_y = float(points[8, 1])
    head = np.zeros((size, size), bool)
    head[:int(min(size, chin_y + 0.15 * w)), :] = True
    r = max(1, int(round(config.hatch_spacing_px / 2)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    out = []
    angle = np.pi / 4
    levels = len(config.hatch_levels)
    fine = 2 * config.hatch_spacing_px / 2 ** (levels - 1)      # the darkest band's spacing
    darker = np.zeros((size, size), bool)
    for i in reversed(range(levels)):            # darkest first: each band excludes darker
        dark = (smooth < config.hatch_levels[i] * skin_grey) & subject & head & ~face
        dark = cv2.morphologyEx(dark.astype(np.uint8), cv2.MORPH_OPEN, kernel) > 0
        band = dark & ~cv2.dilate(darker.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(
            bool)
        out.append((band, fine * 2 ** (levels - 1 - i), angle))
        darker |= dark
    return out


def hatch_layer(regions: list, keep_out: np.ndarray, config: PortraitConfig) -> np.ndarray:
    """Tone regions (`tone_regions`) -> (N, N) bool zigzag hatching, clear of `keep_out`.

    The bands of the dark parts share one direction and never overlap (each band leaves a
    pixel's gap to the darker one), so lines never cross: a cross-hatch mesh would be traced
    as one tangle. Every patch is drawn back and forth (`zigzag`)."""
    canvas = np.zeros(keep_out.shape, np.uint8)
    for region, spacing, angle in regions:
        region = region & ~keep_out
        if not region.any():
            continue
        segs = hatch_segments(region, spacing, angle, config.hatch_min_px)
        for chain in zigzag(segs, region, spacing):
            cv2.polylines(canvas, [np.round(chain).astype(np.int32).reshape(-1, 1, 2)],
                          False, 255, 1, cv2.LINE_8)
    return canvas > 0


def _pt(p):
    return (int(round(p[0])), int(round(p[1])))


# -- the whole portrait ------------------------------------------------------------------------
def _drop_small(mask: np.ndarray, min_px: int) -> np.ndarray:
    if min_px <= 1 or not mask.any():
        return mask
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), 8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_px
    keep[0] = False
    return keep[labels]


def pen_path_px(mask: np.ndarray, pen_px: float) -> tuple:
    """(N, N) bool lines -> (count, labels, (count - 1,) pen path of each 8-connected piece
    [px], (count - 1,) pen lifts of each piece) as the planner draws it (`planner.bands`): a
    thin piece along its centre line, a piece wider than the pen by contours that fill it
    (about its area / pen_px). Lifts: the centre-line strokes `planner.trace` makes of the
    skeleton the contours leave (a branch is a stroke of its own), at least one; a fill's
    nested contours follow each other with next to no travel and add none."""
    count, labels, _, _, wide = planner.pieces(mask, pen_px)
    if count <= 1:
        return count, labels, np.zeros(0), np.zeros(0)
    skeleton = skeletonize(mask > 0)
    centre = np.bincount(labels[skeleton], minlength=count)[1:].astype(float)
    area = np.bincount(labels.ravel(), minlength=count)[1:].astype(float)
    _, covered = planner.bands(mask, pen_px)
    starts = np.array([line[0] for line in planner.trace(skeleton & ~covered)]).reshape(-1, 2)
    lifts = np.bincount(labels[starts[:, 0], starts[:, 1]], minlength=count)[1:]
    return (count, labels, np.where(wide[1:], np.maximum(centre, area / pen_px), centre),
            np.maximum(lifts, 1).astype(float))


def _thin_off(mask: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Lines that do not touch the face drawn hairline: their centre lines only. The weight
    of a line (`planner.bands` fills wide ones) goes to the features; hair, ears and the
    collar keep their shapes at a third of the pen time."""
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    on_face = np.zeros(count, bool)
    on_face[np.unique(labels[face & mask])] = True
    on_face[0] = False
    return (mask & on_face[labels]) | (skeletonize(mask & ~on_face[labels]))


def _weight_by_tone(mask: np.ndarray, gray: np.ndarray, face: np.ndarray, dark: float
                    ) -> np.ndarray:
    """A line's weight follows the photo's tone: the lines keep their width only where the
    frame's grey (smoothed 1 px) is below `dark` x the skin's median grey, the rest is drawn
    as centre lines. FDoG runs on contrast-normalised grey, which makes a blonde's brow or
    the edge of a lit cheek as wide a line as a dark brow; drawn so, a light face gets a
    heavy stare. The lash line, a dark brow, the shadowed side of the nose keep their
    weight."""
    smooth = cv2.GaussianBlur(gray, (0, 0), 1.0).astype(float)
    skin = float(np.median(smooth[face])) if face.any() else float(np.median(smooth))
    return skeletonize(mask) | (mask & (smooth < dark * skin))


def _piece_costs(mask: np.ndarray, config: PortraitConfig) -> tuple:
    """(N, N) bool lines -> (count, labels, (count - 1,) pen path [px], (count - 1,)
    estimated drawing time [s]) of each 8-connected piece: a pen lift and travel
    (`lift_cost_s`) per stroke it is drawn in, plus its pen path at `pen_speed_mm_s`
    (`pen_path_px`)."""
    mm_per_px = config.sheet_mm / mask.shape[0]
    count, labels, path_px, lifts = pen_path_px(mask, config.pen_width_mm / mm_per_px)
    return (count, labels, path_px,
            config.lift_cost_s * lifts + path_px * mm_per_px / config.pen_speed_mm_s)


def _estimate_s(mask: np.ndarray, config: PortraitConfig) -> float:
    """The estimated drawing time of a line mask [s] (`_piece_costs`)."""
    return float(np.sum(_piece_costs(mask, config)[3]))


def _fit_budget(mask: np.ndarray, config: PortraitConfig, budget_s: float | None = None,
                face: np.ndarray | None = None, keep: np.ndarray | None = None
                ) -> np.ndarray:
    """Keep 8-connected pieces of a line mask within the time budget: the pieces that hold
    a pixel of `keep` (if given) always; then those that touch the `face` mask (if given),
    longest first, within `face_share` of the budget; then the longest of all the others.
    The small lines of the face (an eye's corner, a nostril's wing, a crease) carry more of
    a likeness than a long lock of hair; and a drawing cut to the cap keeps its head (hair,
    a hat, the tone) as well as its face."""
    count, labels, path_px, cost = _piece_costs(mask, config)
    budget_s = config.line_budget_s if budget_s is None else budget_s
    if count <= 1 or cost.sum() <= budget_s:
        return mask
    must = np.zeros(count - 1, bool)
    if keep is not None:
        must = np.bincount(labels[keep].ravel(), minlength=count)[1:] > 0
    on_face = np.zeros(count - 1, bool)
    if face is not None:
        on_face = (np.bincount(labels[face].ravel(), minlength=count)[1:] > 0) & ~must
    spent = float(cost[must].sum())
    first = np.flatnonzero(on_face)[np.argsort(-path_px[on_face], kind='stable')]
    first = first[spent + np.cumsum(cost[first]) <= config.face_share * budget_s]
    spent += float(cost[first].sum())
    rest = np.setdiff1d(np.flatnonzero(~must), first)
    rest = rest[np.argsort(-path_px[rest], kind='stable')]
    rest = rest[spent + np.cumsum(cost[rest]) <= budget_s]
    kept = np.zeros(count, bool)
    kept[1 + np.flatnonzero(must)] = True
    kept[1 + first] = True
    kept[1 + rest] = True
    return kept[labels]


def make(image: np.ndarray, box, config: PortraitConfig = PortraitConfig(),
         points: np.ndarray | None = None) -> Portrait:
    """uint8 photo (grey, BGR or BGRA) and a face box (x, y, w, h) -> Portrait.

    `points`: the face's (68, 2) landmarks in photo pixels if known (else located here).
    """
    image = np.asarray(image)
    timings = {}
    t0 = time.perf_counter()
    gray_photo = _face.to_gray(image)
    if points is None:
        points = lm.locate(gray_photo, box)
    t1 = time.perf_counter()
    timings['landmarks_s'] = t1 - t0
    frame = frame_of(points, config)
    size = config.size_px
    colour = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if colour.shape[2] == 4:
        colour = cv2.cvtColor(colour, cv2.COLOR_BGRA2BGR)
    crop, inside = crop_frame(colour, frame, size)
    scale = size / frame[2]
    pts = (points - np.array(frame[:2])) * scale
    gray = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)
    t2 = time.perf_counter()
    timings['frame_s'] = t2 - t1
    subject = subject_mask(colour, points, frame, size, config) & inside
    t3 = time.perf_counter()
    timings['subject_s'] = t3 - t2
    norm = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(4, 4)).apply(gray)
    fcfg = fdog.FdogConfig(sigma_c_px=config.fdog_sigma_c_px, sigma_m_px=config.fdog_sigma_m_px,
                           tau=config.fdog_tau)
    found = fdog.lines(norm.astype(np.float32) / 255.0, fcfg)
    rim = cv2.dilate(subject.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    found &= rim
    t4 = time.perf_counter()
    timings['fdog_s'] = t4 - t3
    replaced = feature_regions(pts, size, config.features)
    face_area = face_hull(pts, size)
    tone = []
    if config.style == 'sketch':
        # the tone replaces the lines inside the dark masses (hair, brows): their outlines
        # stay, their insides are hatched
        blurred = cv2.GaussianBlur(norm, (0, 0), 2.0)
        skin = float(np.median(blurred[face_area]))
        tone = tone_regions(blurred.astype(float), subject, pts, skin, config)
        masses = np.zeros((size, size), np.uint8)
        for region, _, _ in tone:
            masses |= region.astype(np.uint8)
        found &= ~(cv2.erode(masses, np.ones((5, 5), np.uint8)) > 0)
    found &= ~replaced
    found = _drop_small(found, config.min_line_px)
    found = _thin_off(found, face_area)
    found = _weight_by_tone(found, gray, face_area, config.weight_dark)
    found = _fit_budget(found, config, face=face_area)
    features = feature_layer(gray, pts, found, config)
    layers = {'fdog': found, 'features': features}
    art = found | features
    if 'outline' in config.features:
        layers['outline'] = outline_layer(subject, pts, art)
        art = art | layers['outline']
    if config.accents and config.accent_budget_s > 0:
        spots = accents(norm, pts, config) & ~art
        layers['accents'] = _fit_budget(spots, config, config.accent_budget_s)
        art = art | layers['accents']
    if tone:
        keep_out = cv2.dilate((replaced | art).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        # the tone's time: its budget, or what the cap leaves after the lines if less; a
        # tone that does not fit is hatched twice as sparse (lighter, but whole), up to twice
        budget_s = min(config.hatch_budget_s, config.time_cap_s - _estimate_s(art, config))
        hatching = hatch_layer(tone, keep_out, config)
        for _ in range(2):
            if _estimate_s(hatching, config) <= budget_s:
                break
            tone = [(region, 2.0 * spacing, angle) for region, spacing, angle in tone]
            hatching = hatch_layer(tone, keep_out, config)
        hatching = _fit_budget(hatching, config, max(budget_s, 0.0))
        layers['hatching'] = hatching
        art = art | hatching
    # the time cap: whatever the layers' budgets left, the pieces that hold a feature curve
    # or the outline always
    art = _fit_budget(art, config, config.time_cap_s, face=face_area,
                      keep=features | layers.get('outline', False))
    layers = {name: layer & art for name, layer in layers.items()}
    timings['lines_s'] = time.perf_counter() - t4
    timings['total_s'] = time.perf_counter() - t0
    line_art = np.where(art, 255, 0).astype(np.uint8)
    return Portrait(line_art, subject, pts, frame, layers, timings)
