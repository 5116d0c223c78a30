"""edges: Canny with automatic or manual thresholds, smoothing, clean line art."""
import cv2
import numpy as np
import pytest

from betty_vision import edges
from betty_vision import face


def face_crop(image):
    return face.crop(image, face.detect(image)[0])


def test_output_is_binary_mono8_of_the_requested_size(astronaut):
    out = edges.edges(face_crop(astronaut), edges.EdgeConfig(size_px=200))
    assert out.dtype == np.uint8 and out.ndim == 2 and max(out.shape) == 200
    assert set(np.unique(out)) <= {0, 255}


@pytest.mark.parametrize('photo', ['astronaut', 'hopper'])
def test_portrait_gives_lines_not_speckle(photo, request):
    crop = face_crop(request.getfixturevalue(photo))
    out = edges.edges(crop)
    raw = cv2.Canny(edges.resize_longer_side(face.to_gray(crop), 256), 50, 150)
    density = (out > 0).mean()
    assert 0.01 < density < 0.12, density              # a drawing, not a blank or a blot
    count, _, stats, _ = cv2.connectedComponentsWithStats((out > 0).astype(np.uint8), 8)
    assert stats[1:, cv2.CC_STAT_AREA].min() >= edges.DEFAULT_CONFIG.min_component_px
    raw_count, _ = cv2.connectedComponents((raw > 0).astype(np.uint8), connectivity=8)
    assert count < raw_count                             # fewer pieces than plain Canny


def test_features_of_the_face_have_edges(astronaut):
    image = astronaut
    box = face.detect(image)[0]
    out = edges.face_edges(image, box, margin=0.0, config=edges.EdgeConfig(size_px=100))
    # eyes sit in the upper half of a Haar box, the mouth in the lower third
    assert out[20:50, 10:90].any() and out[65:95, 25:75].any()


def test_automatic_thresholds_follow_the_median():
    image = np.full((10, 10), 100, np.uint8)
    assert edges.auto_thresholds(image, 0.33) == (pytest.approx(67), pytest.approx(133))


def test_manual_thresholds_change_the_result(hopper):
    crop = face_crop(hopper)
    low = edges.edges(crop, edges.EdgeConfig(low_threshold=20, high_threshold=60))
    high = edges.edges(crop, edges.EdgeConfig(low_threshold=120, high_threshold=250))
    assert (low > 0).sum() > 1.5 * (high > 0).sum()


def test_flat_image_has_no_edges():
    assert not edges.edges(np.full((64, 64), 128, np.uint8)).any()


def test_small_components_are_removed():
    binary = np.zeros((20, 20), np.uint8)
    binary[2, 2] = 255
    binary[10, 2:15] = 255
    out = edges.remove_small_components(binary, 5)
    assert out[2, 2] == 0 and (out[10, 2:15] == 255).all()


@pytest.mark.parametrize('kwargs', [dict(low_threshold=10), dict(low_threshold=90,
                                    high_threshold=30), dict(size_px=8), dict(auto_sigma=1.5),
                                    dict(gaussian_ksize=4), dict(min_component_px=-1)])
def test_bad_configs_are_rejected(kwargs):
    with pytest.raises(ValueError):
        edges.EdgeConfig(**kwargs)
