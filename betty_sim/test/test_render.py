"""Offscreen pictures: Betty at the board, the head camera, ink on the sheet where it is."""
import os

os.environ.setdefault('MUJOCO_GL', 'egl')

from betty_sim.render import TwinRenderer  # noqa: E402
from betty_sim.twin import Twin  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(scope='module')
def rig():
    tw = Twin()
    rr = TwinRenderer(tw.model, tw.data)
    yield tw, rr
    rr.close()


def test_overview_shows_the_robot(rig):
    tw, rr = rig
    img = rr.render('overview', 400, 300)
    assert img.shape == (300, 400, 3) and img.dtype == np.uint8
    assert img.std() > 20                           # not a blank frame
    # the head is blue (material "head"): some strongly blue pixels
    blue = (img[..., 2] > 150) & (img[..., 0] < 100)
    assert blue.mean() > 0.005


def test_head_camera_has_the_table_size(rig):
    tw, rr = rig
    cam = tw.robot.camera
    img = rr.render('head_camera', cam.width_px, cam.height_px)
    assert img.shape == (cam.height_px, cam.width_px, 3) and img.std() > 5


def test_ink_appears_on_the_sheet_where_the_raster_has_it(rig):
    tw, rr = rig
    raster = np.full(tw.sheet.raster().shape, 255, np.uint8)
    h, w = raster.shape
    raster[h // 8:h // 4, w // 8:w // 4] = 0         # a block near the first corner
    rr.paint_sheet(raster)
    img = rr.render('sheet_top', 480, 480).astype(int)
    dark = img.sum(axis=2) < 200
    rows, cols = np.nonzero(dark)
    assert dark.any()
    # the sheet_top view has the raster's orientation: the block is in the upper left
    assert rows.mean() < 480 * 0.45 and cols.mean() < 480 * 0.45
    rr.paint_sheet(np.full_like(raster, 255))
    img2 = rr.render('sheet_top', 480, 480).astype(int)
    assert (img2.sum(axis=2) < 200).sum() < dark.sum() / 10


def test_too_big_a_picture_is_refused(rig):
    _, rr = rig
    with pytest.raises(ValueError, match='offscreen buffer'):
        rr.render('overview', 5000, 5000)
