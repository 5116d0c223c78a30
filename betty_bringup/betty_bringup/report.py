"""Pure parts of the main job: progress text, the paper8 quantisation cost, the report.

No rclpy here; draw.py feeds it what it observed on the graph.
"""
from __future__ import annotations

import json
import math
import pathlib

import numpy as np

from betty_description import commands

# One exit-code table for every job (draw, drum, track): 0 done, 3 "nothing to do" (no face,
# an unplayable pattern, no face seen), the rest the same for all.
EXIT_DONE = 0
EXIT_FAILED = 1           # anything else: a node died or a stage timed out
EXIT_BAD_ARGUMENTS = 2
EXIT_NOTHING = 3          # the input gives nothing to do: nothing moved
EXIT_LINK_FAILURE = 4
EXIT_INTERRUPTED = 130    # Ctrl-C (128 + SIGINT, the shell's convention)
EXIT_TERMINATED = 143     # SIGTERM (128 + 15)
EXIT_DRAWN = EXIT_PLAYED = EXIT_TRACKED = EXIT_DONE
EXIT_NO_FACE = EXIT_UNPLAYABLE = EXIT_NOTHING

COMMON_REASONS = {
    EXIT_FAILED: 'failed',
    EXIT_BAD_ARGUMENTS: 'bad arguments or unreadable file',
    EXIT_LINK_FAILURE: 'robot link failure',
    EXIT_INTERRUPTED: 'interrupted (Ctrl-C): every node stopped',
    EXIT_TERMINATED: 'terminated (SIGTERM): every node stopped',
}
JOB_REASONS = {
    'draw': {EXIT_DONE: 'drawn', EXIT_NOTHING: 'no face found (nothing drawn)'},
    'drum': {EXIT_DONE: 'played',
             EXIT_NOTHING: 'notes too close together for the arm that must play them: '
                           'nothing played'},
    'track': {EXIT_DONE: 'tracked: the face settled in view',
              EXIT_NOTHING: 'no face seen: the head stayed still'},
}


def exit_reason(job: str, code: int) -> str:
    """The one-line meaning of a job's exit code."""
    return JOB_REASONS[job].get(code) or COMMON_REASONS.get(code, f'exit code {code}')


def progress_line(stage: str, fraction: float, eta_s: float | None, width: int = 30) -> str:
    """One-line progress bar: `[#####.....]  42%  execute  ETA 12 s`."""
    fraction = 0.0 if not math.isfinite(fraction) else min(max(fraction, 0.0), 1.0)
    filled = int(round(width * fraction))
    eta = f'  ETA {eta_s:4.0f} s' if eta_s is not None and math.isfinite(eta_s) else ''
    return f'[{"#" * filled}{"." * (width - filled)}] {100 * fraction:3.0f}%  {stage}{eta}'


def quantised_strokes(strokes_mm, model, protocol: str, to_torso, to_sheet, fk, ik) -> list:
    """Pen-down strokes in sheet mm as the servos would reach them through `protocol`.

    Each point goes sheet -> torso -> IK -> Dynamixel units -> quantised -> FK -> sheet.
    Points the IK cannot reach are left out (the ik_node rejects such plans anyway).
    """
    names = model.arm_joint_names('right')
    out = []
    for stroke in strokes_mm:
        p_torso = to_torso(np.asarray(stroke, float).reshape(-1, 2), model)
        sol = ik(p_torso, arm='right')
        q = np.asarray(sol.q)[np.asarray(sol.ok)]
        if len(q) == 0:
            continue
        position = commands.link_positions(model.rad_to_position(q, names), protocol)
        q_quantised = model.position_to_rad(position, names)
        out.append(to_sheet(fk(q_quantised, arm='right'), model))
    return out


def ink_from_joint_samples(q_rad, model, fk, to_sheet, contact_tol_m: float = 0.0015) -> list:
    """Right-arm joint samples (N, 3) [rad], in time order -> the strokes the pen drew, in
    sheet mm: runs of samples whose pen tip (FK) is within contact_tol_m of the sheet.

    On the robot this is what the servos' own Present Position reports say the pen did.
    """
    q = np.asarray(q_rad, dtype=float).reshape(-1, 3)
    if len(q) == 0:
        return []
    tip = fk(q, arm='right')
    touching = np.abs(tip[:, 1] - model.board.top_y_m) <= contact_tol_m
    strokes, start = [], None
    for k, down in enumerate(np.append(touching, False)):
        if down and start is None:
            start = k
        elif not down and start is not None:
            strokes.append(to_sheet(tip[start:k], model))
            start = None
    return strokes


def peak_torques(efforts_nm: dict, model) -> dict:
    """joint -> {peak_nm, stall_nm, fraction} from the largest |effort| seen per joint."""
    out = {}
    for name in model.joint_names:
        values = efforts_nm.get(name)
        if not values:
            continue
        peak = float(np.max(np.abs(values)))
        stall = model.joint(name).model.stall_torque_nm
        out[name] = {'peak_nm': round(peak, 4), 'stall_nm': stall,
                     'fraction_of_stall': round(peak / stall, 4)}
    return out


def _clean(value):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_report(path, report: dict) -> pathlib.Path:
    path = pathlib.Path(path)
    path.write_text(json.dumps(_clean(report), indent=2, sort_keys=False) + '\n')
    return path
