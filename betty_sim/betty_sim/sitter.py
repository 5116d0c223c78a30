"""The twin's sitter: a board with a face photo in front of the head camera, moving on a
scripted path (visual servoing, paper §4.5). Pure: no rclpy.

    sitter = Sitter.from_file('face.png')           # numbers from betty.yaml `sitter`
    twin = Twin(sitter=sitter)                      # the scene gets the sitter body (mjcf)
    # the twin calls sitter.apply(data, t_s) at every bridge tick: the board follows the path

The path (betty.yaml `sitter.path`): per torso axis (x, y, z)
    centre(t) = center_m + amplitude_m * cos(2 pi t / period_s)      (period 0: that axis still)
so at t = 0 the face stands still at its largest offset (the head must find it: settling),
then it moves sideways (z, robot's right = image right) and up/down (y). The photo is fitted
into the square texture (aspect kept, grey border) with its top up and its left on the image
left as the head camera sees it.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib

import cv2
import numpy as np

from betty_description import default
from betty_description import mjcf

BORDER_RGB = (128, 128, 128)


@dataclasses.dataclass(frozen=True)
class SitterPath:
    """centre(t) [m] in frame torso: center + amplitude * cos(2 pi t / period) per axis."""
    center_m: tuple
    amplitude_m: tuple = (0.0, 0.0, 0.0)
    period_s: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ('center_m', 'amplitude_m', 'period_s'):
            value = np.asarray(getattr(self, name), float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f'sitter path {name} must be 3 finite numbers, '
                                 f'got {getattr(self, name)!r}')
        if min(self.period_s) < 0:
            raise ValueError(f'sitter path period_s must be >= 0, got {self.period_s!r}')

    @classmethod
    def from_robot(cls, robot=None) -> 'SitterPath':
        s = mjcf.sitter_numbers(robot or default())
        return cls(tuple(s['center_m']), tuple(s['amplitude_m']), tuple(s['period_s']))

    def still(self) -> 'SitterPath':
        """The same start, not moving (the face stays where the path starts)."""
        return SitterPath(tuple(self.position_m(0.0)))

    def position_m(self, t_s) -> np.ndarray:
        """t_s scalar or (n,) [s] -> (3,) or (n, 3) board centre [m], frame torso."""
        t = np.asarray(t_s, float)[..., None]
        period = np.asarray(self.period_s, float)
        phase = np.where(period > 0, 2 * math.pi * t / np.where(period > 0, period, 1.0), 0.0)
        return np.asarray(self.center_m) + np.asarray(self.amplitude_m) * np.cos(phase)

    def speed_max_m_s(self) -> float:
        """Largest speed of the board along the path [m/s] (each axis' peak, combined)."""
        period = np.asarray(self.period_s, float)
        amp = np.asarray(self.amplitude_m, float)
        peak = np.where(period > 0, 2 * math.pi * np.abs(amp) / np.where(period > 0, period, 1),
                        0.0)
        return float(np.linalg.norm(peak))


def photo_texture(image_bgr: np.ndarray, size_px: int) -> np.ndarray:
    """(H, W, 3) uint8 BGR photo -> (size, size, 3) uint8 RGB texture: fitted, aspect kept,
    centred on grey."""
    image = np.asarray(image_bgr)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3 or min(
            image.shape[:2]) < 1:
        raise ValueError(f'sitter photo must be an (H, W, 3) uint8 BGR image, got '
                         f'{image.dtype} {image.shape}')
    h, w = image.shape[:2]
    k = size_px / max(h, w)
    nw, nh = max(1, int(round(w * k))), max(1, int(round(h * k)))
    resized = cv2.resize(image, (nw, nh), interpolation=cv2.INTER_AREA)
    out = np.empty((size_px, size_px, 3), np.uint8)
    out[:] = BORDER_RGB
    y0, x0 = (size_px - nh) // 2, (size_px - nw) // 2
    out[y0:y0 + nh, x0:x0 + nw] = resized[:, :, ::-1]
    return out


class Sitter:
    """A photo on the sitter board and its path; attach() to a model that has the sitter body
    (mjcf.load_model(sitter=True)), then apply() sets the board's pose for a sim time."""

    def __init__(self, image_bgr: np.ndarray, path: SitterPath | None = None, robot=None,
                 name: str = 'photo'):
        self.robot = robot or default()
        self.path = path or SitterPath.from_robot(self.robot)
        self.numbers = mjcf.sitter_numbers(self.robot)
        self.texture = photo_texture(image_bgr, self.numbers['texture_px'])
        self.name = name
        self._mocap = None

    @classmethod
    def from_file(cls, photo, path: SitterPath | None = None, robot=None) -> 'Sitter':
        photo = pathlib.Path(photo).expanduser()
        image = cv2.imread(str(photo), cv2.IMREAD_COLOR)
        if image is None:
            raise ValueError(f'sitter photo: cannot read an image from {photo}')
        return cls(image, path, robot, name=photo.name)

    def attach(self, model, data) -> None:
        """Paint the photo into the sitter texture of `model` (before any renderer is made:
        a renderer uploads the textures when it is created) and place the board at t = 0."""
        try:
            body = model.body(mjcf.SITTER_BODY)
            tex = model.texture(mjcf.SITTER_TEXTURE)
        except KeyError:
            raise ValueError('the model has no sitter: load it with '
                             'mjcf.load_model(sitter=True)') from None
        w, h = int(tex.width[0]), int(tex.height[0])
        if (h, w) != self.texture.shape[:2]:
            raise ValueError(f'sitter texture is {w}x{h}, the photo texture '
                             f'{self.texture.shape[1]}x{self.texture.shape[0]}')
        adr = int(tex.adr[0])
        model.tex_data[adr:adr + w * h * 3] = self.texture.reshape(-1)
        self._mocap = int(body.mocapid[0])
        self.apply(data, 0.0)

    def apply(self, data, t_s: float) -> None:
        """Board centre at sim time t_s (mocap pose; MuJoCo moves it at the next step)."""
        if self._mocap is None:
            raise RuntimeError('Sitter.apply before attach')
        data.mocap_pos[self._mocap] = self.path.position_m(t_s)
