"""fdog: flow-based difference of Gaussians (Kang et al. 2007) on images with known lines."""
import numpy as np
import pytest

from betty_vision import fdog


def _disc(size=96, radius=25):
    yy, xx = np.mgrid[0:size, 0:size]
    r = np.hypot(xx - size / 2, yy - size / 2)
    return np.where(r < radius, 0.2, 0.9).astype(np.float32), r


def test_a_dark_disc_gives_one_ring_on_its_dark_side():
    image, r = _disc()
    found = fdog.lines(image)
    assert found.any()
    assert np.all(np.abs(r[found] - 25) < 4)          # on the edge, not anywhere else
    assert np.mean(r[found] < 25) > 0.8                # on the dark side of it
    ring = (np.abs(r - 24) < 1.0)
    assert found[ring].mean() > 0.8                    # closed all around


def test_a_flat_image_has_no_lines():
    assert not fdog.lines(np.full((64, 64), 0.5, np.float32), scale=0.01).any()


def test_the_flow_runs_along_a_vertical_edge():
    image = np.ones((64, 64), np.float32)
    image[:, :32] = 0.0
    tx, ty, coherence = fdog.tangent_flow(image)
    assert np.all(np.abs(ty[10:54, 28:36]) > 0.99)     # tangent vertical at the edge
    assert coherence[32, 31] > 0.9


def test_noise_alone_gives_few_lines_next_to_a_real_edge():
    rng = np.random.default_rng(0)
    image, r = _disc()
    noisy = np.clip(image + rng.normal(0, 0.03, image.shape), 0, 1).astype(np.float32)
    found = fdog.lines(noisy)
    assert np.mean(np.abs(r[found] - 25) < 4) > 0.9


@pytest.mark.parametrize('kwargs', [{'sigma_c_px': 0}, {'rho': 1.5}, {'tau': 1.0},
                                    {'sigma_m_px': float('nan')}])
def test_bad_config_is_rejected(kwargs):
    with pytest.raises(ValueError):
        fdog.FdogConfig(**kwargs)


def test_a_colour_image_is_refused():
    with pytest.raises(ValueError):
        fdog.response(np.zeros((8, 8, 3), np.float32))
