"""params: node parameters -> validated configs; bad values are named."""
import pytest

from betty_vision import params


def test_defaults_build():
    s = params.face_edge_configs({})
    assert s.detector == 'fast' and s.consecutive == 3 and s.interval_s == 1.0
    assert s.edge_config.automatic
    assert params.planner_config({}).mode == 'strokes'


def test_manual_canny_and_dots():
    s = params.face_edge_configs({'canny_mode': 'manual', 'canny_low': 30.0,
                                  'canny_high': 90.0})
    assert (s.edge_config.low_threshold, s.edge_config.high_threshold) == (30.0, 90.0)
    c = params.planner_config({'mode': 'dots', 'pixel_distance': 5})
    assert (c.mode, c.pixel_distance) == ('dots', 5)


@pytest.mark.parametrize('values, word', [
    ({'detector': 'dnn'}, 'detector'), ({'canny_mode': 'magic'}, 'canny_mode'),
    ({'margin': -1.0}, 'margin'), ({'consecutive_detections': 0}, 'consecutive'),
    ({'detection_interval_s': -0.5}, 'detection_interval_s'),
    ({'canny_mode': 'manual', 'canny_low': 90.0, 'canny_high': 10.0}, 'thresholds'),
    ({'min_face_px': 5.0}, 'min_face_px'), ({'photo_min_face_px': 5.0}, 'min_face_px'),
    ({'colour': 1}, 'unknown')])
def test_bad_face_edge_values(values, word):
    with pytest.raises(ValueError, match=word):
        params.face_edge_configs(values)


@pytest.mark.parametrize('values, word', [({'mode': 'spiral'}, 'mode'),
                                          ({'pixel_distance': 0}, 'pixel_distance'),
                                          ({'min_stroke_mm': -1.0}, 'min_stroke_mm')])
def test_bad_planner_values(values, word):
    with pytest.raises(ValueError, match=word):
        params.planner_config(values)


def test_face_index_and_while_drawing_are_checked():
    settings = params.face_edge_configs({'face_index': 1, 'while_drawing': 'queue'})
    assert settings.face_index == 1 and settings.while_drawing == 'queue'
    for bad in ({'face_index': -1}, {'face_index': 1.5}, {'while_drawing': 'replace'},
                {'queue_depth': 0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            params.face_edge_configs(bad)
