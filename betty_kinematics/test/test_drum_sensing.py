"""drum_sensing: hits found in joint positions, as on the robot from position reports."""
import pathlib

import numpy as np
import pytest

from betty_description import default
import betty_kinematics as bk
from betty_kinematics import drum_pattern as dp
from betty_kinematics import drum_planner as pl
from betty_kinematics import drum_sensing as ds

M = default()
PATTERNS = pathlib.Path(__file__).resolve().parent.parent / 'patterns'


@pytest.fixture(scope='module')
def fill():
    return pl.plan(dp.load(PATTERNS / 'rock_fill_100.txt'))


def sampled(plan, dt_s):
    t = np.arange(0.0, plan.duration_s, dt_s)
    q = np.stack([np.interp(t, plan.t_s, plan.q_rad[:, j]) for j in range(6)], -1)
    return t, q


@pytest.mark.parametrize('dt_s', [0.005, 0.02])
def test_every_planned_strike_is_one_hit_where_the_goal_crosses_the_pad(fill, dt_s):
    t, q = sampled(fill, dt_s)
    hits = ds.hits_from_positions(t, q, fill.joint_names)
    assert len(hits) == len(fill.strikes)
    for s in fill.strikes:
        h = min((h for h in hits if (h['pad'], h['arm']) == (s.pad, s.arm)),
                key=lambda h: abs(h['t_s'] - s.t_s))
        # the planned goal crosses the surface lead_s before the beat, going down at the
        # strike speed; joint-linear sampling bends the line a little
        assert h['t_s'] == pytest.approx(s.t_s - fill.params.lead_s, abs=0.2 * dt_s + 1e-3)
        assert h['speed_m_s'] == pytest.approx(s.speed_m_s, rel=0.15)
    assert {h['arm'] for h in hits if h['pad'] == 'snare'} == {'right', 'left'}


def test_lowest_point_is_what_the_planner_aims_at_the_pad(fill):
    geo = pl.reach()
    for (arm, pad), g in geo.items():
        if g is None:
            continue
        low = ds.lowest_point_m(g.q_rad, arm)
        top = next(p.top_y_m for p in M.drum_kit().pads if p.name == pad)
        # at the surface crossing (rel_t 0) the lowest point is on the surface
        k = int(np.argmin(np.abs(g.rel_t_s)))
        assert low[k, 1] == pytest.approx(top, abs=1e-5)


def test_noise_at_the_surface_is_one_hit_and_bad_samples_are_skipped():
    geo = pl.reach()[('left', 'kick')]
    names = M.arm_joint_names('right') + M.arm_joint_names('left')
    right = M.arm_pose('home', 'right')

    def at(height_m):
        if height_m is None:
            return np.full(3, np.nan)
        sol = bk.ik(geo.point_m + [0.0, geo.tip_offset_m + height_m, 0.0], arm='left')
        assert sol.ok
        return sol.q
    # above, dithering across the surface (1 mm), a lost report, up and down again
    heights = [0.02, 0.001, -0.001, 0.001, -0.002, None, 0.02, -0.002]
    t = np.arange(len(heights)) * 0.02
    q = np.array([np.concatenate([right, at(h)]) for h in heights])
    hits = ds.hits_from_positions(t, q, names)
    assert [(h['pad'], h['arm']) for h in hits] == [('kick', 'left')] * 2
    assert hits[0]['t_s'] == pytest.approx(0.02 + 0.02 * 0.5, abs=1e-3)
    assert hits[1]['t_s'] == pytest.approx(0.12 + 0.02 * 0.02 / 0.022, abs=1e-3)
    # (the rounded end's offset moves a little with the declination)
    assert hits[0]['speed_m_s'] == pytest.approx(0.002 / 0.02, rel=0.1)


def test_inputs_are_checked():
    names = M.arm_joint_names('right') + M.arm_joint_names('left')
    with pytest.raises(ValueError, match='q_rad'):
        ds.hits_from_positions([0.0, 1.0], np.zeros((3, 6)), names)
    with pytest.raises(ValueError, match='increasing'):
        ds.hits_from_positions([1.0, 0.0], np.zeros((2, 6)), names)
    with pytest.raises(ValueError, match='lacks'):
        ds.hits_from_positions([0.0, 1.0], np.zeros((2, 5)), names[:5])
    assert ds.hits_from_positions([0.0], np.zeros((1, 6)), names) == []
