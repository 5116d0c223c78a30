"""Coherent line drawing: the flow-based difference of Gaussians (FDoG).

Kang, Lee & Chui, "Coherent Line Drawing" (NPAR 2007), with the edge tangent flow taken
from the smoothed structure tensor (as in Kyprianidis & Döllner 2008) instead of Kang's
iterative ETF filter: the same flow for a fraction of the cost.
1. flow: the structure tensor of the image, smoothed with `sigma_flow_px`; the tangent t(x)
   is its minor eigenvector (along the edges), the gradient g(x) its major one;
2. a 1-D DoG across the edge, along g(x): sum over s of (G_sc(s) - rho G_1.6sc(s)) I(x + s g);
3. a 1-D Gaussian along the flow (a line integral that follows t(x), step 1 px, both ways),
   which joins the DoG responses into long coherent lines and drops isolated specks;
4. a line is where the result H < 0 and 1 + tanh(phi H / scale) < tau: the dark side of an
   edge, with `tau` the line threshold (Kang's formulation; `scale` is the robust spread of
   H so that the threshold does not depend on the photo's contrast).
Input: (H, W) float image in [0, 1]; output: (H, W) bool line mask. Vectorised with
cv2.remap, no Python loop over pixels. Nothing here imports rclpy.
"""
from __future__ import annotations

import dataclasses

import cv2
import numpy as np


@dataclasses.dataclass(frozen=True)
class FdogConfig:
    sigma_c_px: float = 1.0        # DoG centre scale across the edge [px]
    rho: float = 0.99              # weight of the surround Gaussian (1.6 sigma_c)
    sigma_m_px: float = 3.0        # length of the smoothing along the flow [px]
    sigma_flow_px: float = 3.0     # smoothing of the structure tensor [px]
    tau: float = 0.5               # line threshold on 1 + tanh(phi H / scale) (lower: fewer)
    phi: float = 2.0               # sharpness of the threshold

    def __post_init__(self):
        for name in ('sigma_c_px', 'sigma_m_px', 'sigma_flow_px', 'phi'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        if not 0 < self.rho <= 1:
            raise ValueError(f'rho must be in (0, 1], got {self.rho!r}')
        if not 0 < self.tau < 1:
            raise ValueError(f'tau must be in (0, 1), got {self.tau!r}')


def tangent_flow(image: np.ndarray, sigma_flow_px: float = 3.0) -> tuple:
    """(H, W) float image -> (tx, ty, coherence): unit tangent field along edges, and the
    anisotropy (l1 - l2) / (l1 + l2) in [0, 1] of the smoothed structure tensor."""
    img = cv2.GaussianBlur(image.astype(np.float32), (0, 0), 1.0)
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3)
    e = cv2.GaussianBlur(gx * gx, (0, 0), sigma_flow_px)
    f = cv2.GaussianBlur(gx * gy, (0, 0), sigma_flow_px)
    g = cv2.GaussianBlur(gy * gy, (0, 0), sigma_flow_px)
    root = np.sqrt((e - g) ** 2 + 4.0 * f * f)
    l1 = 0.5 * (e + g + root)
    l2 = 0.5 * (e + g - root)
    # minor eigenvector (l2): (l2 - g, f) ~ tangent; fall back to (f, l1 - e) -> stable
    tx, ty = f, l2 - e
    alt = np.abs(tx) + np.abs(ty) < 1e-12
    tx = np.where(alt, 1.0, tx)
    ty = np.where(alt, 0.0, ty)
    norm = np.hypot(tx, ty)
    coherence = np.where(l1 + l2 > 1e-12, (l1 - l2) / np.maximum(l1 + l2, 1e-12), 0.0)
    return (tx / norm).astype(np.float32), (ty / norm).astype(np.float32), coherence


def _sample(field: np.ndarray, x: np.ndarray, y: np.ndarray, nearest=False) -> np.ndarray:
    interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    return cv2.remap(field, x, y, interp, borderMode=cv2.BORDER_REPLICATE)


def response(image: np.ndarray, config: FdogConfig = FdogConfig()) -> np.ndarray:
    """(H, W) float image in [0, 1] -> (H, W) float32 FDoG response H (negative on lines)."""
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 2:
        raise ValueError(f'FDoG needs an (H, W) image, got shape {image.shape}')
    height, width = image.shape
    tx, ty = tangent_flow(image, config.sigma_flow_px)[:2]
    gx, gy = ty, -tx                             # across the edge
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    sc, ss = config.sigma_c_px, 1.6 * config.sigma_c_px
    half = int(np.ceil(3.0 * ss))
    steps = np.arange(-half, half + 1, dtype=np.float32)
    weights = (np.exp(-steps ** 2 / (2 * sc * sc)) / sc
               - config.rho * np.exp(-steps ** 2 / (2 * ss * ss)) / ss)
    weights /= np.sqrt(2 * np.pi)
    dog = np.zeros_like(image)
    for s, w in zip(steps, weights):
        dog += w * _sample(image, xs + s * gx, ys + s * gy)
    # line integral along the flow, both directions, tangent signs kept consistent
    sm = config.sigma_m_px
    length = int(np.ceil(2.0 * sm))
    total = dog.copy()
    norm = np.ones_like(image)
    for sign in (1.0, -1.0):
        px, py = xs.copy(), ys.copy()
        dx, dy = sign * tx, sign * ty
        for k in range(1, length + 1):
            px = np.clip(px + dx, 0, width - 1)
            py = np.clip(py + dy, 0, height - 1)
            w = float(np.exp(-k * k / (2 * sm * sm)))
            total += w * _sample(dog, px, py)
            norm += w
            nx = _sample(tx, px, py, nearest=True)
            ny = _sample(ty, px, py, nearest=True)
            flip = np.where(nx * dx + ny * dy < 0, -1.0, 1.0).astype(np.float32)
            dx, dy = nx * flip, ny * flip
    return total / norm


def lines(image: np.ndarray, config: FdogConfig = FdogConfig(), scale: float | None = None
          ) -> np.ndarray:
    """(H, W) float image in [0, 1] -> (H, W) bool: the FDoG lines (Kang's threshold).

    `scale` normalises the response (default: 3 x its median absolute value over the
    image); pass the same value to threshold several images alike.
    """
    h = response(image, config)
    if scale is None:
        scale = 3.0 * float(np.median(np.abs(h))) + 1e-6
    soft = 1.0 + np.tanh(config.phi * h / scale)
    return (h < 0) & (soft < config.tau)
