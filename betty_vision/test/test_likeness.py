"""likeness: dlib's face descriptor as the measure of a portrait's likeness."""
import numpy as np
import pytest

from betty_description import default
from betty_vision import face
from betty_vision import landmarks as lm
from betty_vision import likeness
from betty_vision import metrics
from betty_vision import planner
from betty_vision import portrait


def _descriptor(photo):
    pts = lm.locate(face.to_gray(photo), face.detect(photo)[0])
    return likeness.describe(photo, pts)


def test_one_person_is_near_and_two_are_far(astronaut, hopper):
    a, h = _descriptor(astronaut), _descriptor(hopper)
    assert a.shape == (128,)
    assert likeness.distance(a, _descriptor(astronaut[:, ::-1].copy())) < likeness.SAME_PERSON
    assert likeness.distance(a, h) > likeness.SAME_PERSON


def test_the_drawing_is_nearer_its_sitter_than_the_other_person(astronaut, hopper):
    gallery = {'collins': _descriptor(astronaut), 'hopper': _descriptor(hopper)}
    for key, photo in (('collins', astronaut), ('hopper', hopper)):
        p = portrait.make(photo, face.detect(photo)[0])
        plan = planner.plan(p.line_art, default().drawing_area)
        ink = metrics.rasterize(plan.strokes, plan.sheet_size_mm, 4.0, 0.5)
        drawing = np.where(ink > 0, 0, 255).astype(np.uint8)
        points = plan.mapping.pixels_to_sheet(p.points[:, 1], p.points[:, 0]) * 4.0
        assert likeness.rank(likeness.describe(drawing, points), gallery, key) == 1


def test_rank_orders_by_distance():
    gallery = {'a': np.zeros(3), 'b': np.ones(3), 'c': np.full(3, 3.0)}
    assert likeness.rank(np.full(3, 0.9), gallery, 'b') == 1
    assert likeness.rank(np.full(3, 0.9), gallery, 'c') == 3
    with pytest.raises(KeyError):
        likeness.rank(np.zeros(3), gallery, 'z')


def test_bad_landmarks_are_refused(astronaut):
    with pytest.raises(ValueError):
        likeness.describe(astronaut, np.zeros((5, 2)))
    with pytest.raises(ValueError):
        likeness.describe(astronaut, np.full((68, 2), np.nan))
