"""ROS parameters of the betty_vision nodes -> validated configs (pure, no rclpy).

Each node declares FACE_EDGE_DEFAULTS / PLANNER_DEFAULTS (name -> typed default) and
validates a proposed set of values with face_edge_configs() / planner_config(), which raise
ValueError naming the bad value (the nodes' on-set callbacks turn it into a rejection).
"""
from __future__ import annotations

import dataclasses

from betty_vision import drawing_guard
from betty_vision import edges
from betty_vision import face
from betty_vision import planner
from betty_vision import portrait

FACE_EDGE_DEFAULTS = {
    'margin': face.DEFAULT_MARGIN,          # crop margin, fraction of the face box per side
    'consecutive_detections': 3,            # stream gate: checks in a row with a face
    'detection_interval_s': 1.0,            # stream gate: least time between checks [s]
    'detector': 'fast',                     # 'fast' (two-pass) or 'paper' (full resolution)
    'min_face_px': face.DEFAULT_CONFIG.min_face_px,
    'photo_min_face_px': face.PHOTO_MIN_FACE_PX,   # /betty/face_image: second look [px]
    'style': 'lines',                       # 'lines', 'sketch' (+ hatching), 'dots' (lines)
    'detail': 'medium',                     # 'low', 'medium', 'high'
    'line_method': 'fdog',                  # 'fdog' (the portrait pipeline) or 'canny' (paper)
    'edge_size_px': edges.DEFAULT_CONFIG.size_px,   # canny: side of the edge image
    'canny_mode': 'auto',                   # 'auto' (from the median) or 'manual'
    'canny_low': 50.0,                      # manual mode thresholds
    'canny_high': 150.0,
    'auto_sigma': edges.DEFAULT_CONFIG.auto_sigma,
    'min_component_px': edges.DEFAULT_CONFIG.min_component_px,
    'face_index': 0,                        # the face drawn: 0 = the largest, 1 = the next
    'while_drawing': 'refuse',              # a photo while a drawing runs: 'refuse', 'queue'
    'queue_depth': 4,                       # while_drawing queue: photos kept at most
    'drawing_quiet_timeout_s': 60.0,        # a drawing with no progress this long is over [s]
    'rearm_after_drawing': False,           # stream gate: re-armed when a drawing is over
}

PLANNER_DEFAULTS = {
    'mode': 'strokes',                      # 'strokes' or 'dots' (the paper)
    'pixel_distance': 10,                   # PD of the dots mode [px]
    'simplify_tol_mm': planner.PlannerConfig.simplify_tol_mm,
    'smooth_mm': planner.PlannerConfig.smooth_mm,
    'min_stroke_mm': planner.PlannerConfig.min_stroke_mm,
    'merge_tol_mm': planner.PlannerConfig.merge_tol_mm,
    'keep_aspect': True,
    'two_opt_passes': planner.PlannerConfig.two_opt_passes,
    'svg_path': '',                         # write each plan as SVG here ('' = do not)
}


@dataclasses.dataclass(frozen=True)
class FaceEdgeSettings:
    detector: str
    detector_config: face.DetectorConfig
    edge_config: edges.EdgeConfig
    margin: float
    consecutive: int
    interval_s: float
    line_method: str = 'fdog'
    portrait_config: portrait.PortraitConfig = portrait.PortraitConfig()
    face_index: int = 0
    while_drawing: str = 'refuse'
    queue_depth: int = 4
    drawing_quiet_timeout_s: float = 60.0
    rearm_after_drawing: bool = False
    photo_min_face_px: float = face.PHOTO_MIN_FACE_PX


def _merged(values: dict, defaults: dict) -> dict:
    unknown = set(values) - set(defaults)
    if unknown:
        raise ValueError(f'unknown parameters {sorted(unknown)}; known: {sorted(defaults)}')
    return {**defaults, **values}


def face_edge_configs(values: dict) -> FaceEdgeSettings:
    p = _merged(values, FACE_EDGE_DEFAULTS)
    if p['detector'] not in ('fast', 'paper'):
        raise ValueError(f"detector must be 'fast' or 'paper', got {p['detector']!r}")
    if p['canny_mode'] not in ('auto', 'manual'):
        raise ValueError(f"canny_mode must be 'auto' or 'manual', got {p['canny_mode']!r}")
    if not p['margin'] >= 0:
        raise ValueError(f"margin must be >= 0, got {p['margin']!r}")
    if not p['detection_interval_s'] >= 0:
        raise ValueError(f"detection_interval_s must be >= 0, got {p['detection_interval_s']!r}")
    if not (isinstance(p['consecutive_detections'], int) and p['consecutive_detections'] >= 1):
        raise ValueError('consecutive_detections must be an integer >= 1, got '
                         f"{p['consecutive_detections']!r}")
    manual = p['canny_mode'] == 'manual'
    edge_config = edges.EdgeConfig(
        size_px=p['edge_size_px'],
        low_threshold=float(p['canny_low']) if manual else None,
        high_threshold=float(p['canny_high']) if manual else None,
        auto_sigma=float(p['auto_sigma']), min_component_px=p['min_component_px'])
    detector_config = face.DetectorConfig(min_face_px=float(p['min_face_px']))
    face.DetectorConfig(min_face_px=float(p['photo_min_face_px']))      # the same bounds
    if p['line_method'] not in ('fdog', 'canny'):
        raise ValueError(f"line_method must be 'fdog' or 'canny', got {p['line_method']!r}")
    portrait_config = portrait.config_for(p['style'], p['detail'])
    if isinstance(p['face_index'], bool) or not isinstance(p['face_index'], int) \
            or p['face_index'] < 0:
        raise ValueError(f"face_index must be an integer >= 0 (0 = the largest face), got "
                         f"{p['face_index']!r}")
    guard = drawing_guard.DrawingGuard(p['while_drawing'], p['drawing_quiet_timeout_s'],
                                       p['queue_depth'])
    return FaceEdgeSettings(p['detector'], detector_config, edge_config, float(p['margin']),
                            p['consecutive_detections'], float(p['detection_interval_s']),
                            p['line_method'], portrait_config, p['face_index'], guard.mode,
                            guard.queue_depth, guard.quiet_timeout_s,
                            bool(p['rearm_after_drawing']), float(p['photo_min_face_px']))


def planner_config(values: dict) -> planner.PlannerConfig:
    p = _merged(values, PLANNER_DEFAULTS)
    return planner.PlannerConfig(
        mode=p['mode'], pixel_distance=p['pixel_distance'],
        simplify_tol_mm=float(p['simplify_tol_mm']), smooth_mm=float(p['smooth_mm']),
        min_stroke_mm=float(p['min_stroke_mm']),
        merge_tol_mm=float(p['merge_tol_mm']), keep_aspect=bool(p['keep_aspect']),
        two_opt_passes=p['two_opt_passes'])
