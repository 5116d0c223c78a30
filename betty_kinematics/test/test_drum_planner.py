"""drum_planner: strikes through the IK, within the speed limits; infeasible notes reported."""
import pathlib

import numpy as np
import pytest

from betty_description import default
import betty_kinematics as bk
from betty_kinematics import drum_pattern as dp
from betty_kinematics import drum_planner as pl
from betty_kinematics import workspace

M = default()
KIT = M.drum_kit()
PATTERNS = pathlib.Path(__file__).resolve().parent.parent / 'patterns'
P = pl.StrikeParams()


def grid(text):
    return dp.parse_grid(text, kit=KIT)


@pytest.fixture(scope='module')
def rock():
    return pl.plan(dp.load(PATTERNS / 'rock_beat_100.h2song'))


def test_each_pad_has_a_strike_within_the_disc_clear_of_the_body():
    geo = pl.reach()
    for pad in KIT.pads:
        arms = [a for a in pl.ARMS if geo[(a, pad.name)] is not None]
        assert arms, f'no arm reaches {pad.name}'
        for arm in arms:
            g = geo[(arm, pad.name)]
            off = np.hypot(g.point_m[0] - pad.center_xz_m[0], g.point_m[2] - pad.center_xz_m[1])
            assert off <= P.pad_margin * pad.radius_m + 1e-9
            assert g.point_m[1] == pytest.approx(pad.top_y_m)
            assert g.declination_deg >= P.min_declination_deg
            # the strike samples: IK round trip onto the vertical line above the point
            tips = bk.fk(g.q_rad, arm)
            assert np.allclose(tips[:, [0, 2]], g.point_m[[0, 2]], atol=1e-6)
            lowest = tips[:, 1] - g.tip_offset_m
            assert lowest.max() == pytest.approx(pad.top_y_m + P.raise_m, abs=1e-6)
            assert lowest.min() == pytest.approx(pad.top_y_m - P.press_m, abs=1e-6)
            assert workspace.clearance(g.q_rad, arm)['torso'].min() >= P.clearance_m
    # the pad on the mid-plane is in reach of both arms, each striking its own side of it;
    # the pads off the mid-plane belong to the arm on their side (betty.yaml drum_kit)
    for pad in KIT.pads:
        reach = {a for a in pl.ARMS if geo[(a, pad.name)] is not None}
        if pad.center_xz_m[1] == 0.0:
            assert reach == {'right', 'left'}, pad.name
            assert geo[('right', pad.name)].point_m[2] > 0 > geo[('left', pad.name)].point_m[2]
        else:
            assert reach == {'right' if pad.center_xz_m[1] > 0 else 'left'}, pad.name
    assert any(pad.center_xz_m[1] == 0.0 for pad in KIT.pads)


def test_rock_beat_every_note_planned_within_speed_limits(rock):
    assert rock.ok, rock.report()
    assert len(rock.strikes) == 48 and not rock.infeasible
    assert pl.joint_speed_excess(rock) <= P.speed_fraction + 1e-9
    assert np.all(np.diff(rock.t_s) > 0)
    home = np.concatenate([M.arm_pose('home', 'right'), M.arm_pose('home', 'left')])
    assert np.allclose(rock.q_rad[0], home) and np.allclose(rock.q_rad[-1], home)
    assert list(rock.joint_names) == M.arm_joint_names('right') + M.arm_joint_names('left')


def test_rock_beat_hand_crosses_the_pad_at_the_beat_minus_lead_going_down(rock):
    geo = pl.reach()
    for s in rock.strikes:
        g = geo[(s.arm, s.pad)]
        cols = slice(0, 3) if s.arm == 'right' else slice(3, 6)
        t = s.t_s - P.lead_s
        q = np.stack([np.interp([t - 1e-3, t, t + 1e-3], rock.t_s, rock.q_rad[:, j])
                      for j in range(cols.start, cols.stop)], -1)
        y = bk.fk(q, s.arm)[:, 1] - g.tip_offset_m
        assert y[1] == pytest.approx(KIT.pad(s.pad).top_y_m, abs=5e-4)
        assert (y[0] - y[2]) / 2e-3 == pytest.approx(s.speed_m_s, rel=0.05)
        assert s.t_s == pytest.approx(rock.offset_s + s.note.t_s)


def test_velocity_sets_the_impact_speed_within_each_lines_limit():
    plan = pl.plan(grid('bpm 60\nsteps_per_beat 1\nhihat xX..\nkick X.x.\n'))
    assert plan.ok, plan.report()
    speed = {(s.pad, s.note.velocity): s.speed_m_s for s in plan.strikes}
    assert speed[('hihat', 0.8)] == pytest.approx(P.strike_speed_m_s)
    assert speed[('hihat', 1.0)] == pytest.approx(P.strike_speed_m_s * 1.25)
    assert speed[('kick', 1.0)] == pytest.approx(P.strike_speed_m_s * 1.25)
    assert pl.joint_speed_excess(plan) <= P.speed_fraction + 1e-9
    # the stroke really goes at that speed through the pad surface
    for s in plan.strikes:
        g = pl.reach()[(s.arm, s.pad)]
        cols = slice(0, 3) if s.arm == 'right' else slice(3, 6)
        t = s.t_s - P.lead_s
        q = np.stack([np.interp([t - 1e-3, t + 1e-3], plan.t_s, plan.q_rad[:, j])
                      for j in range(cols.start, cols.stop)], -1)
        y = bk.fk(q, s.arm)[:, 1] - g.tip_offset_m
        assert (y[0] - y[1]) / 2e-3 == pytest.approx(s.speed_m_s, rel=0.05)
    # soft notes: half speed at most; hard ones: no faster than the line allows
    assert pl.note_speed_m_s(P, 0.1) == pytest.approx(0.5 * P.strike_speed_m_s)
    kit = pl._Kit(M, P)
    snare = pl.reach()[('right', 'snare')]
    hard = pl.strike_for(kit, snare, 1.0)
    assert hard.speed_m_s <= snare.max_speed_m_s + 1e-9
    assert hard.speed_m_s < pl.note_speed_m_s(P, 1.0)        # the stretched arm caps it


def test_simultaneous_notes_go_to_different_arms(rock):
    by_time = {}
    for s in rock.strikes:
        by_time.setdefault(round(s.t_s, 6), []).append(s.arm)
    assert any(len(a) == 2 for a in by_time.values())
    assert all(len(set(a)) == len(a) for a in by_time.values())


def test_fast_roll_is_reported_with_the_time_needed_never_dropped():
    pattern = dp.load(PATTERNS / 'fast_roll.txt')
    plan = pl.plan(pattern)
    assert not plan.ok and len(plan.t_s) == 0
    assert len(plan.strikes) + len(plan.infeasible) == len(pattern.notes)
    for bad in plan.infeasible:
        assert bad.reason == 'too_close'
        assert bad.needed_s > bad.available_s
        assert f'needs {bad.needed_s:.3f} s' in str(bad) and bad.note.source in str(bad)
    # the cycle of one strike bounds what the snare arm can play
    cycle = P.down_s + P.after_s
    assert min(b.needed_s for b in plan.infeasible) >= cycle
    assert 'cannot be played' in plan.report()


def test_notes_just_far_enough_apart_are_playable_and_closer_ones_not():
    # the kick is in reach of the left arm only
    plan = pl.plan(grid('bpm 60\nkick x...\n'))
    need = P.down_s + P.after_s + 2 * P.rest_s
    ok_bpm = 60.0 / (need + 0.02)
    assert pl.plan(grid(f'bpm {ok_bpm:.3f}\nsteps_per_beat 1\nkick xxxx\n')).ok
    too_fast = 60.0 / (need - 0.02)
    bad = pl.plan(grid(f'bpm {too_fast:.3f}\nsteps_per_beat 1\nkick xxxx\n'))
    assert not bad.ok and [b.index for b in bad.infeasible] == [1, 3]
    assert plan.ok


def test_more_notes_at_once_than_hands():
    plan = pl.plan(grid('bpm 100\nhihat x\ntom x\nsnare x\nkick x\n'))
    assert not plan.ok
    assert len(plan.strikes) == 2 and len(plan.infeasible) == 2
    assert {s.arm for s in plan.strikes} == {'right', 'left'}
    assert all(b.reason == 'too_many_at_once' for b in plan.infeasible)


def test_a_pad_no_arm_reaches_is_reported():
    pattern = dp.Pattern(100.0, 0.0, (dp.Note(0.0, 'cowbell', 0.8, 'cowbell', 'test'),),
                         0.6, 'test')
    plan = pl.plan(pattern)
    assert not plan.ok and plan.infeasible[0].reason == 'unreachable'


def test_start_pose_and_params_are_checked():
    with pytest.raises(ValueError, match='start_q'):
        pl.plan(grid('bpm 100\nkick x\n'), start_q=[0.0] * 5)
    with pytest.raises(ValueError, match='strike_speed_m_s'):
        pl.plan(grid('bpm 100\nkick x\n'), params=pl.StrikeParams(strike_speed_m_s=0.0))
    start = np.concatenate([M.arm_pose('home', 'right'), M.arm_pose('home', 'left')]) + 0.05
    plan = pl.plan(grid('bpm 100\nkick x\n'), start_q=start)
    assert plan.ok and np.allclose(plan.q_rad[0], start)


def test_the_shared_pad_is_played_by_the_arm_that_is_free():
    # 8th notes at 240 bpm (0.125 s): faster than one arm's strike cycle, so they alternate
    fast = pl.plan(grid('bpm 240\nsteps_per_beat 2\nsnare xxxxxxxx\n'))
    assert fast.ok, fast.report()
    arms = [s.arm for s in fast.strikes]
    assert all(a != b for a, b in zip(arms, arms[1:]))
    assert pl.joint_speed_excess(fast) <= P.speed_fraction + 1e-9
    # both hands over one pad: they stay clear of each other all the way
    gap = workspace.arms_gap(fast.q_rad[:, :3], fast.q_rad[:, 3:])
    assert gap.min() >= P.clearance_m
    # quarter notes at 60 bpm: one arm can play them all and does (no travel for the other)
    slow = pl.plan(grid('bpm 60\nsteps_per_beat 1\nsnare xxxx\n'))
    assert slow.ok and len({s.arm for s in slow.strikes}) == 1
    # a hi-hat note at the same time takes the right arm: the snare goes to the left one
    both = pl.plan(grid('bpm 60\nsteps_per_beat 1\nsnare x\nhihat x\n'))
    assert {(s.pad, s.arm) for s in both.strikes} == {('snare', 'left'), ('hihat', 'right')}
    # and a kick at the same time takes the left arm: the snare goes to the right one
    both = pl.plan(grid('bpm 60\nsteps_per_beat 1\nsnare x\nkick x\n'))
    assert {(s.pad, s.arm) for s in both.strikes} == {('snare', 'right'), ('kick', 'left')}


def test_rock_beat_keeps_the_arms_apart(rock):
    gap = workspace.arms_gap(rock.q_rad[:, :3], rock.q_rad[:, 3:])
    assert gap.min() >= P.clearance_m


def test_a_trajectory_that_brings_the_arms_together_is_reported():
    p = np.array([0.27, -0.22, 0.0])              # in reach of both hands
    qr, ql = bk.ik(p, arm='right').q, bk.ik(p, arm='left').q
    home = np.concatenate([M.arm_pose('home', 'right'), M.arm_pose('home', 'left')])
    t = np.array([0.0, 1.0, 2.0, 3.0])
    q = np.stack([home, np.concatenate([qr, home[3:]]), np.concatenate([qr, ql]), home])
    note = dp.Note(1.0, 'snare', 0.8, 'snare', 'g.txt:2')
    strikes = (pl.Strike(0, note, 'right', 'snare', 1.0, p, 0.3),
               pl.Strike(1, note, 'left', 'snare', 2.9, p, 0.3))
    clash = pl._arm_clashes(M, P, t, q, strikes)
    assert [c.reason for c in clash] == ['arms_collide'] * len(clash) and clash
    assert {c.index for c in clash} <= {0, 1}
    assert 'would come within' in str(clash[0]) and 'g.txt:2' in str(clash[0])
    # apart: no report
    q_apart = np.stack([home, np.concatenate([qr, home[3:]]), home, home])
    assert pl._arm_clashes(M, P, t, q_apart, strikes) == ()
