"""The head camera of the twin as a stream: frames at a rate in SIM time. Pure: no rclpy.

    stream = HeadCameraStream(twin, rate_hz=15.0)
    twin.advance(0.02)
    if stream.due():
        t_s, rgb = stream.grab()          # (H, W, 3) uint8 RGB, betty.yaml camera size

A frame is due when the sim time reaches the next frame time; it is rendered from the
twin's state at that moment (`head_camera` of the generated scene: on the pan/tilt head,
resolution and fovy from betty.yaml `camera`) and carries that sim time, so a consumer that
runs on the frames' stamps sees the sim's own time, whatever the wall clock does. If the sim
skipped past several frame times at once, one frame is rendered (at the current time) and
the schedule continues from it: frames are never invented after the fact.
"""
from __future__ import annotations

import math

import numpy as np

CAMERA = 'head_camera'


class CameraRenderer:
    """One camera's offscreen renderer, made for speed: no shadows, reflections or skybox (the
    background is black). With software EGL this renders a 640x480 frame in ~12 ms instead of
    ~60 ms, so the camera can stream at 15 Hz next to the physics on one core."""

    def __init__(self, model, data, width_px: int, height_px: int, camera: str = CAMERA):
        from betty_sim.render import ensure_headless_gl
        ensure_headless_gl()
        import mujoco
        gl = model.vis.global_
        if width_px > gl.offwidth or height_px > gl.offheight:
            raise ValueError(f'camera size {width_px}x{height_px} exceeds the offscreen '
                             f'buffer {gl.offwidth}x{gl.offheight} of the scene')
        self.data = data
        self.camera = camera
        try:
            self._renderer = mujoco.Renderer(model, height_px, width_px)
        except mujoco.FatalError as exc:
            raise RuntimeError(f'cannot render the {camera}: {exc}; offscreen rendering needs '
                               'MUJOCO_GL=egl in the environment before mujoco is '
                               'imported') from None
        flags = self._renderer.scene.flags
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX):
            flags[flag] = False

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB from the camera, the twin's state now."""
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        self._renderer.close()


class HeadCameraStream:

    def __init__(self, twin, rate_hz: float, renderer=None):
        if isinstance(rate_hz, bool) or not (isinstance(rate_hz, (int, float))
                                             and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f'camera rate_hz must be a finite number > 0, got {rate_hz!r}')
        self.twin = twin
        self.period_s = 1.0 / float(rate_hz)
        cam = twin.robot.camera
        self.size_px = (int(cam.width_px), int(cam.height_px))
        self.renderer = renderer or CameraRenderer(twin.model, twin.data, *self.size_px)
        self.next_s = twin.time_s
        self.frames = 0
        self.skipped = 0           # frame times the sim passed without a frame

    def due(self) -> bool:
        # half a physics step of slack: sim time is a sum of steps
        return self.twin.time_s + 0.5 * self.twin.dt >= self.next_s

    def grab(self) -> tuple:
        """-> (sim time [s], (H, W, 3) uint8 RGB frame) rendered now."""
        t = self.twin.time_s
        late = int((t + 0.5 * self.twin.dt - self.next_s) // self.period_s)
        self.skipped += max(0, late)
        self.next_s += (max(0, late) + 1) * self.period_s
        rgb = self.renderer.render()
        self.frames += 1
        return t, rgb

    def close(self) -> None:
        self.renderer.close()

    def restart(self) -> None:
        """Schedule from now (after a twin reset)."""
        self.next_s = self.twin.time_s


def image_fields(rgb: np.ndarray) -> dict:
    """(H, W, 3) uint8 RGB -> the sensor_msgs/Image fields (encoding rgb8, packed rows)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f'expected an (H, W, 3) RGB frame, got {rgb.shape}')
    h, w = rgb.shape[:2]
    return {'height': h, 'width': w, 'encoding': 'rgb8', 'is_bigendian': 0, 'step': 3 * w,
            'data': rgb.tobytes()}
