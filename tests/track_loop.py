"""The head-tracking loop in one process, on sim time: the twin, its head camera,
face.detect and the IBVS controller (no ROS graph). A test double of the node graph of
`betty track` for tests/test_track.py and the in-process anchor of bench/track.py.
"""
from __future__ import annotations

import dataclasses
import os
import time

import numpy as np


@dataclasses.dataclass
class LoopSample:
    t_s: float                       # the frame's sim time
    error_frac: float | None
    error_px: tuple | None
    box: tuple | None
    mode: str
    pan_cmd_rad: float
    tilt_cmd_rad: float
    pan_rad: float                   # measured at the frame
    tilt_rad: float
    detect_s: float                  # wall time of face.detect on this frame
    moved: bool                      # a command was sent for this frame


def simulate(photo, duration_s: float = 20.0, rate_hz: float = 15.0, config=None,
             keep_every_s: float = 0.0, still: bool = False):
    """The twin, its head camera, face.detect and the IBVS controller in one process, on sim
    time. A command takes effect `detect_s` (its own measured wall time) after its frame, so
    the loop pays for its vision as the node graph does; the sim waits meanwhile.

    -> (samples: [LoopSample], frames: [(t_s, bgr)] every keep_every_s (0 = none))."""
    os.environ.setdefault('MUJOCO_GL', 'egl')
    from betty_sim.camera_stream import HeadCameraStream
    from betty_sim.sitter import Sitter
    from betty_sim.sitter import SitterPath
    from betty_sim.twin import Twin

    from betty_vision import face
    from betty_vision import head_tracker
    sitter = Sitter.from_file(photo)
    if still:
        sitter.path = SitterPath.from_robot(sitter.robot).still()
    twin = Twin(sitter=sitter, ink=False, contacts=False)
    ctl = head_tracker.HeadTracker.from_robot(twin.robot,
                                              config or head_tracker.TrackerConfig())
    stream = HeadCameraStream(twin, rate_hz)
    chunk_s = 1.0 / twin.settings.rate_hz
    pending = []                                 # (apply at sim time, q)
    samples, frames = [], []
    next_keep = 0.0
    last_box = None
    try:
        while twin.time_s < duration_s:
            twin.advance(chunk_s)
            while pending and pending[0][0] <= twin.time_s + 1e-9:
                _, q = pending.pop(0)
                twin.on_joint_command(list(head_tracker.JOINTS), list(q),
                                      [ctl.config.max_rate_rad_s] * 2)
            if not stream.due():
                continue
            t_s, rgb = stream.grab()
            bgr = np.ascontiguousarray(rgb[:, :, ::-1])
            t0 = time.perf_counter()
            box = head_tracker.choose_face(face.detect(bgr), last_box)
            detect_s = time.perf_counter() - t0
            step = ctl.update(t_s, box)
            last_box = box if box is not None else (
                None if step.mode != head_tracker.HOLD else last_box)
            if step.moved:
                pending.append((t_s + detect_s, step.q_rad.copy()))
            q = twin.joint_state()[0]
            samples.append(LoopSample(
                t_s, step.error_frac,
                None if step.error_px is None else tuple(float(v) for v in step.error_px),
                box, step.mode, float(step.q_rad[0]), float(step.q_rad[1]), float(q[0]),
                float(q[1]), detect_s, step.moved))
            if keep_every_s and t_s + 1e-9 >= next_keep:
                frames.append((t_s, bgr))
                next_keep = t_s + keep_every_s
    finally:
        stream.close()
    return samples, frames
