"""Line art from a face crop: Canny edges (paper §4.5, Fig. 9) with smoothing and cleanup.

Pipeline (each step a field of `EdgeConfig`):
1. grey, resized so that the longer side is `size_px` (the edge image's resolution);
2. CLAHE contrast normalisation (`clahe_clip`, 0 = off): faces lit differently give
   similar line density;
3. a bilateral filter (`bilateral_*`, d = 0 = off) that flattens skin texture but keeps
   the contours of eyes, mouth, nose, hair and jaw, then a small Gaussian (`gaussian_ksize`);
4. Canny. Thresholds: `low_threshold` / `high_threshold` as given (the paper's manual
   mode), or automatic when both are None (the default): from the median m of the smoothed
   image, low = (1 - auto_sigma) m, high = (1 + auto_sigma) m;
5. removal of connected edge pieces (8-connected) smaller than `min_component_px`.
Output: (H, W) uint8, 255 on edges, 0 elsewhere (mono8). Nothing here imports rclpy.
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from betty_vision import face as _face


@dataclasses.dataclass(frozen=True)
class EdgeConfig:
    size_px: int = 256                 # longer side of the edge image [px]
    low_threshold: float | None = None   # Canny hysteresis thresholds; None = automatic
    high_threshold: float | None = None
    auto_sigma: float = 0.33           # automatic thresholds: (1 -/+ sigma) x median
    clahe_clip: float = 2.0            # CLAHE clip limit, 0 = off
    clahe_tiles: int = 4               # CLAHE tile grid (tiles x tiles)
    bilateral_d: int = 7               # bilateral neighbourhood diameter [px], 0 = off
    bilateral_sigma_color: float = 40.0
    bilateral_sigma_space: float = 5.0
    gaussian_ksize: int = 3            # odd kernel size, 1 = off
    min_component_px: int = 30         # edge pieces with fewer pixels are removed

    def __post_init__(self):
        if isinstance(self.size_px, bool) or not isinstance(self.size_px, int) or \
                self.size_px < 16:
            raise ValueError(f'size_px must be an integer >= 16, got {self.size_px!r}')
        manual = (self.low_threshold, self.high_threshold)
        if (manual[0] is None) != (manual[1] is None):
            raise ValueError('give both Canny thresholds or neither (automatic), got '
                             f'low={manual[0]!r}, high={manual[1]!r}')
        if manual[0] is not None and not 0 <= manual[0] <= manual[1]:
            raise ValueError(f'Canny thresholds need 0 <= low <= high, got low={manual[0]!r},'
                             f' high={manual[1]!r}')
        if not 0 <= self.auto_sigma < 1:
            raise ValueError(f'auto_sigma must be in [0, 1), got {self.auto_sigma!r}')
        if not self.clahe_clip >= 0 or self.clahe_tiles < 1:
            raise ValueError(f'CLAHE needs clip >= 0 and tiles >= 1, got '
                             f'{self.clahe_clip!r}, {self.clahe_tiles!r}')
        if self.bilateral_d < 0 or not self.bilateral_sigma_color > 0 or \
                not self.bilateral_sigma_space > 0:
            raise ValueError('bilateral filter needs d >= 0 and sigmas > 0, got '
                             f'{self.bilateral_d!r}, {self.bilateral_sigma_color!r}, '
                             f'{self.bilateral_sigma_space!r}')
        if self.gaussian_ksize < 1 or self.gaussian_ksize % 2 == 0:
            raise ValueError(f'gaussian_ksize must be odd and >= 1, got {self.gaussian_ksize!r}')
        if self.min_component_px < 0:
            raise ValueError(f'min_component_px must be >= 0, got {self.min_component_px!r}')

    @property
    def automatic(self) -> bool:
        return self.low_threshold is None


DEFAULT_CONFIG = EdgeConfig()


def auto_thresholds(smoothed: np.ndarray, sigma: float = 0.33) -> tuple:
    """(low, high) Canny thresholds from the median of a uint8 image."""
    median = float(np.median(smoothed))
    return max(0.0, (1.0 - sigma) * median), min(255.0, (1.0 + sigma) * median)


def remove_small_components(binary: np.ndarray, min_px: int) -> np.ndarray:
    """Drop 8-connected pieces of a binary image with fewer than min_px pixels -> 0/255."""
    mask = (np.asarray(binary) > 0).astype(np.uint8)
    if min_px <= 1 or not mask.any():
        return mask * 255
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_px
    keep[0] = False
    return np.where(keep[labels], 255, 0).astype(np.uint8)


def resize_longer_side(gray: np.ndarray, size_px: int) -> np.ndarray:
    height, width = gray.shape[:2]
    scale = size_px / max(height, width)
    size = (max(1, int(round(width * scale))), max(1, int(round(height * scale))))
    if size == (width, height):
        return gray
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC
    return cv2.resize(gray, size, interpolation=interp)


def smooth(gray: np.ndarray, config: EdgeConfig = DEFAULT_CONFIG) -> np.ndarray:
    """Steps 1-3: resize, contrast normalisation, edge-preserving smoothing."""
    out = resize_longer_side(_face.to_gray(gray), config.size_px)
    if config.clahe_clip > 0:
        tiles = (config.clahe_tiles, config.clahe_tiles)
        out = cv2.createCLAHE(clipLimit=config.clahe_clip, tileGridSize=tiles).apply(out)
    if config.bilateral_d > 0:
        out = cv2.bilateralFilter(out, config.bilateral_d, config.bilateral_sigma_color,
                                  config.bilateral_sigma_space)
    if config.gaussian_ksize > 1:
        out = cv2.GaussianBlur(out, (config.gaussian_ksize, config.gaussian_ksize), 0)
    return out


def edges(image: np.ndarray, config: EdgeConfig = DEFAULT_CONFIG) -> np.ndarray:
    """A uint8 image (grey/BGR/BGRA, typically a face crop) -> (H, W) uint8 edges 0/255."""
    smoothed = smooth(image, config)
    if config.automatic:
        low, high = auto_thresholds(smoothed, config.auto_sigma)
    else:
        low, high = config.low_threshold, config.high_threshold
    found = cv2.Canny(smoothed, low, high, L2gradient=True)
    return remove_small_components(found, config.min_component_px)


def face_edges(image: np.ndarray, box, margin: float = _face.DEFAULT_MARGIN,
               config: EdgeConfig = DEFAULT_CONFIG) -> np.ndarray:
    """Edges of the face `box` of `image`, cropped with `margin` on each side."""
    return edges(_face.crop(image, box, margin), config)
