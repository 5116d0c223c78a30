"""Edge image -> ordered pen strokes on the sheet, in sheet millimetres.

Sheet frame (2-D, mm): the drawing area of betty.yaml seen from above, origin at its corner
(x'_start, -z'_end) of the right-arm frame; u = x' - x'_start runs forward (image columns),
v = z' + z'_end runs to the robot's right (image rows), so u in [0, W'], v in [0, H'] and a
plot with u to the right and v down shows the portrait upright (paper eq. 14-15, Fig. 10).
`drawing_path` turns sheet mm into torso metres.

Pixel mapping (eq. 14-15): x' = x W'/W + x'_start, z' = z H'/H - z'_end for pixel column x
and row z of a W x H image. With `keep_aspect` (the default) one scale s = min(W'/W, H'/H)
serves both axes and the image is centred in the area; with keep_aspect=False the mapping is
the paper's, exactly.

Two modes:
- `dots` (the paper): the pixel reduction of Fig. 11 keeps edge pixels row by row, and each
  kept pixel becomes one dot (pen-up above it, pen-down, pen-up), in raster order.
  Reading of Fig. 11 and its text ("measure the distance between pixels ... omit not more
  than two pixels in consecutive pixels"): rows are walked top to bottom, each row left to
  right; the first edge pixel of a row is kept, and a later one only if it lies at least PD
  columns from the last pixel kept in that row. With PD = 3 a run of consecutive pixels
  keeps one and omits the next two (the figure's fourth row); PD = 1 keeps every pixel.
  The distance is measured within a row only, as the text describes; vertical lines are
  therefore not thinned.
- `strokes` (default): thin to 1 px (skimage skeletonize), trace 8-connected pixels into
  polylines; lines wider than the pen are drawn as wide as they are, by contours that fill
  them (`bands`, `fill_bands`); map to mm, merge strokes whose ends lie within
  `merge_tol_mm`, simplify (Douglas-Peucker, `simplify_tol_mm`), drop strokes shorter
  than `min_stroke_mm`, order them to cut pen-up travel (greedy nearest neighbour with
  reversal from `start_mm`, then 2-opt over the stroke order with reversal and Or-opt
  moves of runs of up to 3 strokes, in turn until neither improves); then each closed
  stroke (a filled line's contour, an eye's ring) starts at its point nearest its
  neighbours and the order is improved again (`rotate_loops`, `loop_rounds` rounds).
An empty edge image gives an empty Plan whose `message` says so. Nothing here imports rclpy.
"""
from __future__ import annotations

import dataclasses
import time

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial import cKDTree
from skimage.morphology import skeletonize

MODES = ('strokes', 'dots')


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    mode: str = 'strokes'
    pixel_distance: int = 10          # PD of the dots mode [px] (the paper drew with PD = 10)
    simplify_tol_mm: float = 0.2      # Douglas-Peucker tolerance [mm]
    smooth_mm: float = 0.5            # Gaussian smoothing of traced strokes along the arc [mm]
    min_stroke_mm: float = 1.5        # shorter strokes are dropped [mm]
    merge_tol_mm: float = 1.2         # strokes whose ends are this close are joined [mm]
    keep_aspect: bool = True          # one scale for both image axes, centred
    two_opt_passes: int = 30          # upper bound on 2-opt passes and local-search rounds
    pen_width_mm: float = 0.5         # line width of the pen (the twin's sheet draws with it)
    fill_bands: bool = True           # lines wider than the pen: drawn as wide, see `bands`
    start_mm: tuple = (0.0, 0.0)      # pen position before the first stroke, sheet mm
    loop_rounds: int = 2              # rounds of `rotate_loops` (0: closed strokes as traced)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {self.mode!r}')
        pd = self.pixel_distance
        if isinstance(pd, bool) or not isinstance(pd, (int, np.integer)) or pd < 1:
            raise ValueError(f'pixel_distance must be an integer >= 1, got {pd!r}')
        for name in ('simplify_tol_mm', 'smooth_mm', 'min_stroke_mm', 'merge_tol_mm',
                     'pen_width_mm'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0 and np.isfinite(value)):
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
        if self.two_opt_passes < 0:
            raise ValueError(f'two_opt_passes must be >= 0, got {self.two_opt_passes!r}')
        if isinstance(self.loop_rounds, bool) or not isinstance(self.loop_rounds, int) \
                or self.loop_rounds < 0:
            raise ValueError(f'loop_rounds must be an integer >= 0, got {self.loop_rounds!r}')
        if len(self.start_mm) != 2:
            raise ValueError(f'start_mm must be (u, v), got {self.start_mm!r}')


@dataclasses.dataclass(frozen=True)
class SheetMapping:
    """Image pixel (row, col) -> sheet (u, v) mm: u = col * su + u0, v = row * sv + v0."""
    mm_per_px_col: float
    mm_per_px_row: float
    offset_u_mm: float
    offset_v_mm: float
    width_mm: float      # W' of the drawing area
    height_mm: float     # H'

    @classmethod
    def fit(cls, area, image_shape, keep_aspect: bool = True) -> 'SheetMapping':
        """Mapping of an image of `image_shape` (H, W, ...) into a DrawingArea (metres)."""
        height_px, width_px = int(image_shape[0]), int(image_shape[1])
        if height_px < 1 or width_px < 1:
            raise ValueError(f'image shape {tuple(image_shape)} has no pixels')
        width_mm, height_mm = 1000.0 * area.width_m, 1000.0 * area.height_m
        su, sv = width_mm / width_px, height_mm / height_px        # eq. 14-15
        if not keep_aspect:
            return cls(su, sv, 0.0, 0.0, width_mm, height_mm)
        s = min(su, sv)
        return cls(s, s, 0.5 * (width_mm - s * width_px), 0.5 * (height_mm - s * height_px),
                   width_mm, height_mm)

    @property
    def sheet_size_mm(self) -> tuple:
        return (self.width_mm, self.height_mm)

    def pixels_to_sheet(self, rows, cols) -> np.ndarray:
        """(N,) rows, (N,) cols [px] -> (N, 2) (u, v) [mm]."""
        rows = np.asarray(rows, dtype=float)
        cols = np.asarray(cols, dtype=float)
        return np.stack([cols * self.mm_per_px_col + self.offset_u_mm,
                         rows * self.mm_per_px_row + self.offset_v_mm], axis=-1)


@dataclasses.dataclass
class Plan:
    """Ordered pen strokes. strokes[i]: (N_i, 2) (u, v) sheet mm; N_i == 1 is a dot."""
    strokes: list
    sheet_size_mm: tuple
    mode: str
    message: str = ''
    stats: dict = dataclasses.field(default_factory=dict)
    mapping: SheetMapping | None = None   # pixel -> sheet mapping used
    unordered: list | None = None         # strokes mode: the same strokes before ordering

    @property
    def is_empty(self) -> bool:
        return len(self.strokes) == 0


def _as_binary(edge_image) -> np.ndarray:
    image = np.asarray(edge_image)
    if image.ndim != 2:
        raise ValueError(f'edge image must be 2-D (H, W), got shape {image.shape}')
    return image > 0


# -- dots: the paper's pixel reduction (Fig. 11) ------------------------------------------
def reduce_pixels(edge_image, pixel_distance: int) -> tuple:
    """Fig. 11: kept edge pixels -> ((K,) rows, (K,) cols) in raster order."""
    if pixel_distance < 1:
        raise ValueError(f'pixel distance must be >= 1, got {pixel_distance!r}')
    rows, cols = np.nonzero(_as_binary(edge_image))       # raster order already
    keep = np.zeros(rows.size, bool)
    last_row, last_col = -1, 0
    for k in range(rows.size):
        r, c = rows[k], cols[k]
        if r != last_row or c - last_col >= pixel_distance:
            keep[k] = True
            last_row, last_col = r, c
    return rows[keep], cols[keep]


def plan_dots(edge_image, mapping: SheetMapping, pixel_distance: int) -> Plan:
    rows, cols = reduce_pixels(edge_image, pixel_distance)
    points = mapping.pixels_to_sheet(rows, cols)
    strokes = [p[None, :] for p in points]
    message = '' if strokes else 'empty edge image: nothing to draw'
    return Plan(strokes, mapping.sheet_size_mm, 'dots', message, {'dots': len(strokes)}, mapping)


# -- strokes: trace, merge, simplify, order ------------------------------------------------
def trace(skeleton) -> list:
    """1-px-wide binary image -> list of (N, 2) int arrays of (row, col), 8-connected.

    Each pixel belongs to one polyline; a polyline that ends next to a pixel of an earlier
    one (a junction) takes that pixel as its last point, so branches stay connected.
    """
    mask = _as_binary(skeleton)
    height, width = mask.shape
    wp = width + 2
    padded = np.zeros((height + 2, wp), bool)
    padded[1:-1, 1:-1] = mask
    flat = padded.ravel()
    on = bytearray(flat.astype(np.uint8).tobytes())
    visited = bytearray(len(on))
    # 4-neighbours first: walking prefers straight steps over diagonal shortcuts
    offsets = (-wp, wp, -1, 1, -wp - 1, -wp + 1, wp - 1, wp + 1)
    pixels = np.flatnonzero(flat)
    if pixels.size == 0:
        return []
    degree = np.zeros(flat.size, np.int8)
    for off in offsets:
        degree[pixels] += flat[pixels + off]
    endpoints = pixels[degree[pixels] <= 1]

    def walk(p, line):
        while True:
            nxt = -1
            for off in offsets:
                q = p + off
                if on[q] and not visited[q]:
                    nxt = q
                    break
            if nxt < 0:
                recent = line[-3:]
                for off in offsets:
                    q = p + off
                    if on[q] and visited[q] and q not in recent:
                        line.append(q)
                        break
                return line
            visited[nxt] = 1
            line.append(nxt)
            p = nxt

    lines = []
    for p in endpoints.tolist():
        if not visited[p]:
            visited[p] = 1
            lines.append(walk(p, [p]))
    for p in pixels.tolist():
        if not visited[p]:
            visited[p] = 1
            forward = walk(p, [p])
            backward = walk(p, [p])
            lines.append(backward[:0:-1] + forward)
    out = []
    for line in lines:
        idx = np.asarray(line)
        out.append(np.stack([idx // wp - 1, idx % wp - 1], axis=1))
    return out


def pieces(binary, pen_px: float) -> tuple:
    """The 8-connected pieces of a line image and which are wider than the pen -> (count,
    labels, (H, W) distance of each pixel to the paper, (count,) d_max: each piece's largest
    distance, (count,) bool: d_max >= 1 + pen_px / 2, the pieces `bands` fills; label 0 is
    the paper)."""
    mask = _as_binary(binary).astype(np.uint8)
    count, labels = cv2.connectedComponents(mask, connectivity=8)
    dist = cv2.distanceTransform(np.pad(mask, 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    d_max = np.zeros(count)
    ink = mask > 0
    np.maximum.at(d_max, labels[ink], dist[ink])
    return count, labels, dist, d_max, d_max >= 1.0 + 0.5 * pen_px


def bands(binary, pen_px: float) -> tuple:
    """Lines wider than the pen -> (contour polylines, skeleton pixels they make redundant).

    The line art's weight is part of the likeness (a dark brow, the shadowed side of the
    nose, a lock of hair are wide lines), and one pen pass along the centre would draw them
    all hairline thin. Each 8-connected piece whose half width (the largest distance of its
    pixels to the paper, `d_max`) reaches 1 + pen_px / 2 is drawn as the pen would fill it:
    closed contours at distance 1, 1 + pen_px, ... from the paper while they stay half a
    pen inside the centre; its centre line (the skeleton) only where a gap wider than a
    pen is left between the innermost contour and the centre.
    -> ([(N, 2) int (row, col), closed], (H, W) bool: skeleton pixels to leave out)"""
    mask = _as_binary(binary).astype(np.uint8)
    count, labels, dist, d_max, wide = pieces(mask, pen_px)
    if count <= 1:
        return [], np.zeros(mask.shape, bool)
    contours = []
    d_last = np.zeros(count)
    level = 1.0
    while True:
        live = wide & (level <= d_max - 0.5 * pen_px)
        if not live[1:].any():
            break
        ring = (dist >= level) & live[labels]
        found, _ = cv2.findContours(ring.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        for c in found:
            c = c.reshape(-1, 2)[:, ::-1]
            if len(c) >= 3:
                contours.append(np.vstack([c, c[:1]]))
        d_last[live] = level
        level += pen_px
    covered = wide & (d_max - d_last <= pen_px)
    return contours, covered[labels] & (mask > 0)


def polyline_length(points) -> float:
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _drop_collinear(points: np.ndarray) -> np.ndarray:
    """Remove interior points lying exactly on the line of their neighbours (no error)."""
    if len(points) < 3:
        return points
    d1 = points[1:-1] - points[:-2]
    d2 = points[2:] - points[1:-1]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    dot = np.einsum('ij,ij->i', d1, d2)
    keep = np.ones(len(points), bool)
    keep[1:-1] = (np.abs(cross) > 1e-9 * (1.0 + np.abs(dot))) | (dot <= 0)
    return points[keep]


def resample(points, step_mm: float) -> np.ndarray:
    """(N, 2) polyline -> (M, 2) points every step_mm of arc length, both ends kept."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return points
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    if arc[-1] <= step_mm:
        return points[[0, -1]] if arc[-1] > 0 else points[:1]
    at = np.linspace(0.0, arc[-1], int(np.ceil(arc[-1] / step_mm)) + 1)
    return np.stack([np.interp(at, arc, points[:, 0]), np.interp(at, arc, points[:, 1])],
                    axis=1)


def smooth(points, sigma_mm: float, step_mm: float = 0.2) -> np.ndarray:
    """A traced pixel chain -> a smooth curve: resampled every step_mm, each coordinate
    filtered with a Gaussian of sigma_mm along the arc (closed loops wrap around), both ends
    of an open stroke kept where they were (junctions stay joined). sigma_mm = 0: as is.

    Pixel chains move in 45-degree steps; without this their staircase stays in the plan
    (Douglas-Peucker keeps every step larger than its tolerance).
    """
    points = np.asarray(points, dtype=float)
    if sigma_mm <= 0 or len(points) < 3:
        return points
    closed = np.linalg.norm(points[0] - points[-1]) < 1e-9
    dense = resample(points, step_mm)
    if len(dense) < 3:
        return dense
    sigma = sigma_mm / step_mm
    if closed:
        out = gaussian_filter1d(dense[:-1], sigma, axis=0, mode='wrap')
        return np.vstack([out, out[:1]])
    # reflect about the ends (odd extension) so the curve keeps its direction there
    pad = min(len(dense) - 1, int(np.ceil(3 * sigma)))
    head = 2 * dense[0] - dense[pad:0:-1]
    tail = 2 * dense[-1] - dense[-2:-pad - 2:-1]
    ext = gaussian_filter1d(np.vstack([head, dense, tail]), sigma, axis=0, mode='nearest')
    out = ext[pad:pad + len(dense)]
    out[0], out[-1] = dense[0], dense[-1]
    return out


def simplify(points, tolerance_mm: float) -> np.ndarray:
    """Douglas-Peucker: (N, 2) polyline -> (M, 2), M <= N, ends kept, every dropped point
    within tolerance_mm of the simplified polyline."""
    return simplify_all([points], tolerance_mm)[0]


def simplify_all(polylines, tolerance_mm: float) -> list:
    """`simplify` of every (N_i, 2) polyline, all at once: each round of Douglas-Peucker
    splits every open span of every polyline with one set of array operations (a span's
    split depends on that span only, so the result is the one span-by-span recursion gives:
    the farthest inner point, the first of equals, kept if farther than tolerance_mm)."""
    lines = [_drop_collinear(np.asarray(p, dtype=float)) for p in polylines]
    if tolerance_mm <= 0 or not lines:
        return lines
    sizes = np.array([len(p) for p in lines])
    if sizes.max() < 3:
        return lines
    pts = np.concatenate(lines)
    keep = np.zeros(len(pts), bool)
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    keep[first] = True
    keep[first + sizes - 1] = True
    long = sizes >= 3
    lo, hi = first[long], (first + sizes - 1)[long]          # open spans, both ends kept
    while lo.size:
        inner = hi - lo - 1
        span = np.repeat(np.arange(lo.size), inner)
        offset = np.arange(span.size) - np.repeat(np.cumsum(inner) - inner, inner)
        idx = lo[span] + 1 + offset
        p, seg = pts[lo], pts[hi] - pts[lo]
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        rel = pts[idx] - p[span]
        line = seg_len[span] > 1e-12
        cross = np.abs(rel[:, 0] * seg[span, 1] - rel[:, 1] * seg[span, 0])
        dist = np.where(line, cross / np.where(line, seg_len[span], 1.0),
                        np.hypot(rel[:, 0], rel[:, 1]))
        starts = np.cumsum(inner) - inner
        far = np.maximum.reduceat(dist, starts)
        at = np.minimum.reduceat(np.where(dist == far[span], idx, len(pts)), starts)
        split = far > tolerance_mm
        mid = at[split]
        keep[mid] = True
        lo = np.concatenate([lo[split], mid])
        hi = np.concatenate([mid, hi[split]])
        wide = hi - lo >= 2
        lo, hi = lo[wide], hi[wide]
    return [pts[a:a + n][keep[a:a + n]] for a, n in zip(first, sizes)]


def merge_strokes(strokes, tolerance_mm: float) -> list:
    """Join polylines whose ends lie within tolerance_mm (closest pairs first, no loops)."""
    n = len(strokes)
    if n < 2 or tolerance_mm <= 0:
        return list(strokes)
    ends = np.empty((2 * n, 2))
    for i, s in enumerate(strokes):
        ends[2 * i], ends[2 * i + 1] = s[0], s[-1]
    pairs = cKDTree(ends).query_pairs(tolerance_mm, output_type='ndarray')
    if len(pairs) == 0:
        return list(strokes)
    dist = np.linalg.norm(ends[pairs[:, 0]] - ends[pairs[:, 1]], axis=1)
    partner = np.full(2 * n, -1)
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in pairs[np.argsort(dist, kind='stable')]:
        if partner[a] >= 0 or partner[b] >= 0:
            continue
        ra, rb = find(a // 2), find(b // 2)
        if ra == rb:
            continue
        partner[a], partner[b] = b, a
        parent[ra] = rb
    used = np.zeros(n, bool)
    merged = []
    for i in range(n):
        if used[i]:
            continue
        if partner[2 * i] >= 0 and partner[2 * i + 1] >= 0:
            continue            # a middle piece: reached from a chain's free end
        free_end = 2 * i if partner[2 * i] < 0 else 2 * i + 1
        chain = []
        end = free_end
        while True:
            k = end // 2
            used[k] = True
            piece = strokes[k] if end % 2 == 0 else strokes[k][::-1]
            chain.append(piece if not chain else piece[1:])
            exit_end = end ^ 1
            nxt = partner[exit_end]
            if nxt < 0:
                break
            end = nxt
        merged.append(np.concatenate(chain, axis=0))
    return merged


def _endpoints(strokes):
    """-> (K,) complex first points, (K,) complex last points of the strokes."""
    if len(strokes) == 0:
        return np.zeros(0, complex), np.zeros(0, complex)
    starts = np.array([s[0] for s in strokes], dtype=float)
    ends = np.array([s[-1] for s in strokes], dtype=float)
    return starts[:, 0] + 1j * starts[:, 1], ends[:, 0] + 1j * ends[:, 1]


def _start_point(start_mm) -> complex:
    """start_mm (u, v) -> complex; None (free start: the first stroke costs no travel) ->
    NaN, which `_travel` counts as no distance."""
    return complex(np.nan, np.nan) if start_mm is None else complex(start_mm[0], start_mm[1])


def _travel(p, q):
    """|p - q| [mm], 0 where either end is the free start (NaN)."""
    d = np.abs(p - q)
    return np.where(np.isnan(d), 0.0, d)


def order_greedy(strokes, start_mm=(0.0, 0.0)) -> list:
    """Nearest neighbour from start_mm, each stroke entered at its nearer end (start_mm
    None: from the end of the first stroke as given, as vpype's linesort)."""
    n = len(strokes)
    if n == 0:
        return []
    starts, ends = _endpoints(strokes)
    remaining = np.ones(n, bool)
    out = []
    if start_mm is None:
        out.append(strokes[0])
        remaining[0] = False
        pos = ends[0]
    else:
        pos = complex(start_mm[0], start_mm[1])
    for _ in range(n - len(out)):
        ds = np.where(remaining, np.abs(starts - pos), np.inf)
        de = np.where(remaining, np.abs(ends - pos), np.inf)
        i, j = int(np.argmin(ds)), int(np.argmin(de))
        if de[j] < ds[i]:
            out.append(strokes[j][::-1])
            remaining[j] = False
            pos = starts[j]
        else:
            out.append(strokes[i])
            remaining[i] = False
            pos = ends[i]
    return out


def two_opt(strokes, start_mm=(0.0, 0.0), max_passes: int = 30) -> list:
    """2-opt over the stroke order with reversal: reversing a run of strokes (each one flipped)
    when that shortens the pen-up travel from start_mm (None: a free start) through all
    strokes."""
    n = len(strokes)
    if n < 2 or max_passes <= 0:
        return list(strokes)
    a, b = _endpoints(strokes)            # entry and exit of each stroke in its order
    order = np.arange(n)
    flipped = np.zeros(n, bool)
    start = _start_point(start_mm)
    for _ in range(max_passes):
        improved = False
        for i in range(n):
            prev_exit = start if i == 0 else b[i - 1]
            js = np.arange(i, n)
            nxt_entry = a[js[:-1] + 1]
            # cost after j: |b_j - a_{j+1}| (0 when j is the last)
            after_old = np.zeros(js.size)
            after_new = np.zeros(js.size)
            if js.size > 1:
                after_old[:-1] = np.abs(b[js[:-1]] - nxt_entry)
                after_new[:-1] = np.abs(a[i] - nxt_entry)
            if i == 0 and start_mm is None:          # a free start: no travel to a run
                delta = after_new - after_old
            else:
                delta = (np.abs(prev_exit - b[js]) + after_new
                         - np.abs(prev_exit - a[i]) - after_old)
            k = int(np.argmin(delta))
            if delta[k] < -1e-9:
                j = i + k
                seg = slice(i, j + 1)
                a[seg], b[seg] = b[seg][::-1].copy(), a[seg][::-1].copy()
                order[seg] = order[seg][::-1].copy()
                flipped[seg] = ~flipped[seg][::-1]
                improved = True
        if not improved:
            break
    return [strokes[k][::-1] if f else strokes[k] for k, f in zip(order, flipped)]


def or_opt(strokes, start_mm=(0.0, 0.0), max_moves: int | None = None,
           max_run: int = 3) -> list:
    """Or-opt over the stroke order: move a run of up to max_run consecutive strokes, as it
    is or reversed, into the gap where it shortens the pen-up travel from start_mm (None: a
    free start) most;
    best move first, until no move helps (or max_moves, default 4 n, moves were made).
    Each round evaluates every run against every gap at once: O(n^2) memory and time."""
    n = len(strokes)
    if n < 3:
        return list(strokes)
    a, b = _endpoints(strokes)                 # entry / exit of each stroke, in order
    order = np.arange(n)
    flipped = np.zeros(n, bool)
    start = _start_point(start_mm)
    max_moves = 4 * n if max_moves is None else max_moves
    for _ in range(max_moves):
        x = np.concatenate([[start], b])       # gap g lies between stroke g-1 and stroke g
        y = np.concatenate([a, [np.nan]])      # (gap 0 after the start, gap n at the end)
        last = np.isnan(y.real)
        base = np.where(last, 0.0, _travel(x, y))
        best = (-1e-9, None)
        gaps = np.arange(n + 1)
        for k in range(1, min(max_run, n - 1) + 1):
            i = np.arange(n - k + 1)
            seg_in, seg_out = a[i], b[i + k - 1]
            before = x[i]
            after_exists = i + k < n
            after = np.where(after_exists, y[np.minimum(i + k, n)], 0)
            gain = _travel(before, seg_in) + np.where(
                after_exists, np.abs(seg_out - after) - _travel(before, after), 0.0)
            ins_f = (_travel(x[None, :], seg_in[:, None])
                     + np.where(last[None, :], 0.0, np.abs(seg_out[:, None] - y[None, :]))
                     - base[None, :])
            ins_r = (_travel(x[None, :], seg_out[:, None])
                     + np.where(last[None, :], 0.0, np.abs(seg_in[:, None] - y[None, :]))
                     - base[None, :])
            touching = (gaps[None, :] >= i[:, None]) & (gaps[None, :] <= (i + k)[:, None])
            for reverse, ins in ((False, ins_f), (True, ins_r)):
                delta = np.where(touching, np.inf, ins) - gain[:, None]
                flat = int(np.argmin(delta))
                if delta.flat[flat] < best[0]:
                    best = (delta.flat[flat], (k, flat // (n + 1), flat % (n + 1), reverse))
        if best[1] is None:
            break
        k, i, g, reverse = best[1]
        run = np.arange(i, i + k)
        keep = np.r_[0:i, i + k:n]
        pos = g if g < i else g - k            # the gap's index once the run is taken out
        ra, rb, ro, rf = a[run], b[run], order[run], flipped[run]
        if reverse:
            ra, rb = rb[::-1], ra[::-1]
            ro, rf = ro[::-1], ~rf[::-1]
        a = np.concatenate([a[keep][:pos], ra, a[keep][pos:]])
        b = np.concatenate([b[keep][:pos], rb, b[keep][pos:]])
        order = np.concatenate([order[keep][:pos], ro, order[keep][pos:]])
        flipped = np.concatenate([flipped[keep][:pos], rf, flipped[keep][pos:]])
    return [strokes[k][::-1] if f else strokes[k] for k, f in zip(order, flipped)]


OR_OPT_MAX_STROKES = 600          # above this, Or-opt's n^2 rounds cost too much: 2-opt only


def order_strokes(strokes, start_mm=(0.0, 0.0), max_passes: int = 30) -> list:
    """Greedy nearest neighbour with reversal, then 2-opt and Or-opt in turn until neither
    improves (each with reversal), measured from start_mm (None: a free start, the pen-up
    travel between strokes only, vpype's measure)."""
    return improve_order(order_greedy(strokes, start_mm), start_mm, max_passes)


def improve_order(seq, start_mm=(0.0, 0.0), max_passes: int = 30) -> list:
    """2-opt and Or-opt in turn on an order (e.g. the greedy one) until neither improves."""
    best = pen_up_mm(seq, start_mm)
    for _ in range(max(1, max_passes)):
        seq = two_opt(seq, start_mm, max_passes)
        if len(seq) <= OR_OPT_MAX_STROKES:
            seq = or_opt(seq, start_mm)
        length = pen_up_mm(seq, start_mm)
        if length >= best - 1e-9:
            break
        best = length
    return seq


def _closed(stroke, close_mm: float) -> bool:
    return (len(stroke) >= 3 and float(np.linalg.norm(stroke[0] - stroke[-1])) <= close_mm
            and polyline_length(stroke) > 2 * close_mm)


def rotate_loops(strokes, close_mm: float, start_mm=(0.0, 0.0), rounds: int = 2,
                 max_passes: int = 30) -> list:
    """An order of strokes -> the same strokes, each closed one (ends within close_mm)
    started at its point nearest to the end of the stroke before it and the start of the one
    after it, and the order improved again (`improve_order`), `rounds` times; the shortest
    pen-up travel from start_mm of the rounds (or the order given)."""
    seq = [np.asarray(s, dtype=float) for s in strokes]
    best, best_up = list(seq), pen_up_mm(seq, start_mm)
    if not any(_closed(s, close_mm) for s in seq):
        return best
    for _ in range(rounds):
        for i, s in enumerate(seq):
            if not _closed(s, close_mm):
                continue
            ring = s[:-1] if float(np.linalg.norm(s[0] - s[-1])) < 1e-12 else s
            cost = np.zeros(len(ring))
            if i > 0:
                cost += np.linalg.norm(ring - seq[i - 1][-1], axis=1)
            elif start_mm is not None:
                cost += np.linalg.norm(ring - np.asarray(start_mm, dtype=float), axis=1)
            if i + 1 < len(seq):
                cost += np.linalg.norm(ring - seq[i + 1][0], axis=1)
            k = int(np.argmin(cost))
            seq[i] = np.vstack([ring[k:], ring[:k], ring[k:k + 1]])
        seq = improve_order(seq, start_mm, max_passes)
        up = pen_up_mm(seq, start_mm)
        if up < best_up - 1e-9:
            best, best_up = list(seq), up
    return best


def pen_up_mm(strokes, start_mm=None) -> float:
    """Pen-up travel between consecutive strokes [mm] (plus from start_mm, if given)."""
    if len(strokes) == 0:
        return 0.0
    starts, ends = _endpoints(strokes)
    total = float(np.sum(np.abs(starts[1:] - ends[:-1])))
    if start_mm is not None:
        total += abs(starts[0] - complex(start_mm[0], start_mm[1]))
    return total


def edge_points_mm(edge_image, mapping: SheetMapping) -> np.ndarray:
    """Every edge pixel -> (N, 2) sheet mm (the target for fidelity metrics)."""
    rows, cols = np.nonzero(_as_binary(edge_image))
    return mapping.pixels_to_sheet(rows, cols)


def plan_strokes(edge_image, mapping: SheetMapping, config: PlannerConfig) -> Plan:
    t0 = time.perf_counter()
    binary = _as_binary(edge_image)
    skeleton = skeletonize(binary)
    contours = []
    if config.fill_bands:
        contours, covered = bands(binary, config.pen_width_mm / mapping.mm_per_px_col)
        skeleton &= ~covered
    t1 = time.perf_counter()
    traced = trace(skeleton) + contours
    strokes = [mapping.pixels_to_sheet(p[:, 0], p[:, 1]) for p in traced]
    t2 = time.perf_counter()
    strokes = merge_strokes(strokes, config.merge_tol_mm)
    strokes = simplify_all([smooth(s, config.smooth_mm) for s in strokes],
                           config.simplify_tol_mm)
    strokes = [s for s in strokes if polyline_length(s) >= max(config.min_stroke_mm, 1e-9)]
    t3 = time.perf_counter()
    unordered = strokes
    greedy = order_greedy(strokes, config.start_mm)
    greedy_up = pen_up_mm(greedy)
    strokes = improve_order(greedy, config.start_mm, config.two_opt_passes)
    if config.loop_rounds:
        strokes = rotate_loops(strokes, config.merge_tol_mm, config.start_mm,
                               config.loop_rounds, config.two_opt_passes)
    t4 = time.perf_counter()
    stats = {'traced': len(traced), 'strokes': len(strokes),
             'pen_up_greedy_mm': greedy_up, 'pen_up_mm': pen_up_mm(strokes),
             'time_skeleton_s': t1 - t0, 'time_trace_s': t2 - t1,
             'time_merge_simplify_s': t3 - t2, 'time_order_s': t4 - t3}
    if not traced:
        message = 'empty edge image: nothing to draw'
    elif not strokes:
        message = (f'all {len(traced)} traced strokes are shorter than min_stroke_mm '
                   f'{config.min_stroke_mm}: nothing to draw')
    else:
        message = ''
    return Plan(strokes, mapping.sheet_size_mm, 'strokes', message, stats, mapping, unordered)


def plan(edge_image, area, config: PlannerConfig = PlannerConfig()) -> Plan:
    """Edge image (H, W) (nonzero = edge) + DrawingArea (betty.yaml) -> Plan in sheet mm."""
    binary = _as_binary(edge_image)
    mapping = SheetMapping.fit(area, binary.shape, config.keep_aspect)
    if config.mode == 'dots':
        result = plan_dots(binary, mapping, config.pixel_distance)
    else:
        result = plan_strokes(binary, mapping, config)
    return result
