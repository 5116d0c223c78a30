"""The pure parts of `betty track`: settling time and steady error of the face's centre
error, and the pictures (annotated frames, contact sheet, plot). No rclpy; track.py feeds
them what it saw on the graph, tests/test_track.py and bench/track.py use them directly.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

SETTLE_BAND = 0.10          # the bound: |face centre - image centre| / image width
TIGHT_BAND = 0.05           # a second, tighter settling time for the report
SHEET_FRAMES = 12           # frames on the contact sheet


def settling_time_s(times_s, error_frac, band: float):
    """The first frame time from which every frame WITH a face has error < band (frames
    without a face are skipped: a missed detection is not the face leaving); None if the
    last face frame is outside the band or no face was seen."""
    t = np.asarray(times_s, float)
    e = np.array([np.nan if v is None else v for v in error_frac], float)
    seen = ~np.isnan(e)
    if not seen.any():
        return None
    outside = np.nonzero(seen & (e >= band))[0]
    if outside.size == 0:
        return float(t[np.nonzero(seen)[0][0]])
    after = np.nonzero(seen & (np.arange(t.size) > outside[-1]))[0]
    return float(t[after[0]]) if after.size else None


def metrics(times_s, error_frac, band: float = SETTLE_BAND) -> dict:
    """Per-frame (time [s], |error| / width or None) -> settling time and steady error."""
    t = np.asarray(times_s, float)
    e = np.array([np.nan if v is None else v for v in error_frac], float)
    settled = settling_time_s(t, e, band)
    out = {'frames': int(t.size), 'frames_with_face': int(np.sum(~np.isnan(e))),
           'band_frac': band, 'settling_time_s': settled,
           'settling_time_5pct_s': settling_time_s(t, e, TIGHT_BAND),
           'start_s': float(t[0]) if t.size else None,
           'initial_error_frac': None}
    first = np.nonzero(~np.isnan(e))[0]
    if first.size:
        out['initial_error_frac'] = float(e[first[0]])
    if settled is not None:
        after = t >= settled
        steady = e[after & ~np.isnan(e)]
        out.update({
            'steady_frames': int(after.sum()),
            'steady_missed_frames': int(np.sum(after & np.isnan(e))),
            'steady_error_mean_frac': float(steady.mean()),
            'steady_error_rms_frac': float(np.sqrt(np.mean(steady ** 2))),
            'steady_error_p95_frac': float(np.percentile(steady, 95)),
            'steady_error_max_frac': float(steady.max())})
    return out


def annotate(bgr, box, error_px, error_frac, t_s, mode) -> np.ndarray:
    """A frame with the image centre (cyan cross), the face box (green) and the centre error
    (arrow from the image centre to the face centre, red) and a caption."""
    img = bgr.copy()
    h, w = img.shape[:2]
    c = (w // 2, h // 2)
    cv2.drawMarker(img, c, (255, 255, 0), cv2.MARKER_CROSS, 30, 2)
    band_px = int(round(SETTLE_BAND * w))
    cv2.circle(img, c, band_px, (255, 255, 0), 1, cv2.LINE_AA)
    if box is not None:
        x, y, bw, bh = (int(v) for v in box)
        cv2.rectangle(img, (x, y), (x + bw, y + bh), (0, 220, 0), 3)
        fc = (int(round(x + bw / 2)), int(round(y + bh / 2)))
        cv2.arrowedLine(img, c, fc, (0, 0, 255), 2, cv2.LINE_AA, tipLength=0.15)
        text = (f't={t_s:5.2f}s err {100 * error_frac:4.1f}% '
                f'({error_px[0]:+.0f},{error_px[1]:+.0f})px')
    else:
        text = f't={t_s:5.2f}s no face ({mode})'
    cv2.rectangle(img, (0, h - 34), (w, h), (0, 0, 0), -1)
    cv2.putText(img, text, (8, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.75, (255, 255, 255), 2,
                cv2.LINE_AA)
    return img


def contact_sheet(tiles, columns: int = 4, tile_width_px: int = 320) -> np.ndarray:
    """Annotated frames -> one grid image (row-major, in time order)."""
    if not tiles:
        raise ValueError('contact sheet: no frames')
    h, w = tiles[0].shape[:2]
    th = int(round(h * tile_width_px / w))
    small = [cv2.resize(t, (tile_width_px, th), interpolation=cv2.INTER_AREA) for t in tiles]
    rows = math.ceil(len(small) / columns)
    sheet = np.full((rows * (th + 4) + 4, columns * (tile_width_px + 4) + 4, 3), 40, np.uint8)
    for k, tile in enumerate(small):
        r, col = divmod(k, columns)
        y, x = 4 + r * (th + 4), 4 + col * (tile_width_px + 4)
        sheet[y:y + th, x:x + tile_width_px] = tile
    return sheet


def plot(rows: dict, path, band: float = SETTLE_BAND, settled_s=None, title: str = ''):
    """rows: t_s, error_frac (None = no face), pan_cmd, tilt_cmd [rad] per frame, and
    joint_t_s, pan, tilt [rad] measured -> a two-panel PNG at `path`."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = np.asarray(rows['t_s'], float)
    e = np.array([np.nan if v is None else 100 * v for v in rows['error_frac']], float)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ax1.plot(rows['joint_t_s'], rows['pan'], color='tab:blue', label='pan measured')
    ax1.plot(rows['joint_t_s'], rows['tilt'], color='tab:orange', label='tilt measured')
    ax1.plot(t, rows['pan_cmd'], '--', color='tab:blue', lw=1, label='pan command / hold')
    ax1.plot(t, rows['tilt_cmd'], '--', color='tab:orange', lw=1, label='tilt command / hold')
    ax1.set_ylabel('head joint [rad]')
    ax1.legend(loc='upper right', fontsize=8, ncol=2)
    ax1.grid(alpha=0.3)
    ax2.plot(t, e, '.-', ms=3, lw=0.8, color='tab:red', label='|face centre - image centre|')
    missed = np.isnan(e)
    if missed.any():
        ax2.plot(t[missed], np.zeros(missed.sum()), 'x', color='gray', ms=4,
                 label='no face detected')
    ax2.axhline(100 * band, color='k', ls=':', label=f'{100 * band:.0f} % of the width')
    if settled_s is not None:
        ax2.axvline(settled_s, color='tab:green', ls='--',
                    label=f'settled at {settled_s:.2f} s')
    ax2.set_xlabel('sim time [s]')
    ax2.set_ylabel('centre error [% of image width]')
    ax2.set_ylim(bottom=0)
    ax2.legend(loc='upper right', fontsize=8)
    ax2.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(str(path), dpi=100)
    plt.close(fig)


def pick_frames(frames: list, count: int = SHEET_FRAMES) -> list:
    """`count` frames (t_s, ...) spread evenly over the run (first and last included)."""
    if len(frames) <= count:
        return list(frames)
    idx = np.unique(np.round(np.linspace(0, len(frames) - 1, count)).astype(int))
    return [frames[i] for i in idx]
