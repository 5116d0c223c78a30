"""The robot table and its loader: typed access, bad files named by key, servo units."""
import copy
import math
import pathlib
import re

from betty_description.model import ModelError
from betty_description.model import parse
import numpy as np
import pytest
import yaml

from betty_description import default
from betty_description import load

M = default()
YAML_PATH = pathlib.Path(M.path)


def mutated(edit):
    raw = copy.deepcopy(M.raw)
    edit(raw)
    return raw


def set_joint(joint, **fields):
    def edit(raw):
        for j in raw['joints']:
            if j['name'] == joint:
                j.update(fields)
    return edit


def test_packaged_table_loads_with_the_papers_structure():
    assert M.joint_names[:4] == ['head_pan', 'head_tilt', 'head_swing', 'mouth']
    assert [j.servo_id for j in M.joints] == list(range(1, 11))
    assert {j.model.name for j in M.joints[:4]} == {'AX-12'}
    assert {j.model.name for j in M.joints[4:]} == {'RX-64'}
    for arm in ('right', 'left'):                  # paper Table 2
        rows = M.dh[arm]
        assert [r.a_m for r in rows] == [0.0, M.l0_m, M.l1_m]
        assert [r.alpha_rad for r in rows] == pytest.approx([math.pi / 2, math.pi / 2, 0.0])
        assert [r.d_m for r in rows] == [0.0, 0.0, 0.0]
    np.testing.assert_array_equal(M.shoulder_offset_m('right'), [M.t0_m, 0, M.t1_m])
    np.testing.assert_array_equal(M.shoulder_offset_m('left'), [M.t0_m, 0, -M.t1_m])
    assert M.arm_joint_names('left') == ['l_shoulder_frontal', 'l_shoulder_lateral', 'l_elbow']
    assert M.board.top_y_m == pytest.approx(M.board.center_m[1] + 0.5 * M.board.size_m[1])
    assert M.limits_rad().shape == (10, 2)
    assert (M.limits_rad()[:, 0] <= M.limits_rad()[:, 1]).all()
    assert M.max_speeds_rad_s(['head_pan', 'r_elbow']).tolist() == [5.34, 6.67]
    assert M.arm_pose('home').shape == (3,)


def comment_before(text, key):
    """The comment lines right above the top-level `key:` of the YAML text."""
    lines = text.split('\n')
    i = lines.index(f'{key}:')
    block = []
    while i > 0 and lines[i - 1].startswith('#'):
        i -= 1
        block.append(lines[i])
    return '\n'.join(reversed(block))


def test_every_estimate_is_marked():
    """Every number the paper does not give says 'estimate', on its line or, for a block
    of estimates, in the comment above the block."""
    text = YAML_PATH.read_text()
    keys = r'l0_m|l1_m|t0_m|t1_m|center_m|size_m|pen_lift_m|width_m|height_m|x_start_m|' \
           r'z_end_m|fovy_rad'
    seen = set()
    for line in text.split('\n'):
        m = re.match(rf'\s+({keys}):', line)
        if m:
            seen.add(m.group(1))
            assert 'estimate' in line, f'unmarked estimate: {line.strip()}'
    assert seen == set(keys.split('|'))
    joints = comment_before(text, 'joints')
    for field in ('zero_offset_rad', 'direction', 'limits'):
        assert any('estimate' in ln for ln in joints.split('\n') if f'{field}:' in ln), field
    for block in ('body', 'twin'):
        assert 'estimate' in comment_before(text, block).lower(), block


@pytest.mark.parametrize('edit, key', [
    (lambda r: r['geometry'].pop('l0_m'), 'geometry.l0_m'),
    (lambda r: r.pop('board'), 'betty.board'),
    (lambda r: r['board'].pop('pen_lift_m'), 'board.pen_lift_m'),
    (lambda r: r['drawing_area'].pop('z_end_m'), 'drawing_area.z_end_m'),
    (lambda r: r['dh']['left'][1].pop('alpha_rad'), r'dh.left[1].alpha_rad'),
    (lambda r: r['joints'][6].pop('max_rad'), 'joints[6](r_elbow).max_rad'),
    (lambda r: r['servo_models']['RX-64'].pop('max_speed_rad_s'),
     'servo_models.RX-64.max_speed_rad_s'),
    (lambda r: r['camera'].pop('fovy_rad'), 'camera.fovy_rad'),
    (lambda r: r['poses'].pop('home'), 'poses.home'),
])
def test_missing_key_is_named(edit, key):
    with pytest.raises(ModelError, match=re.escape(key)):
        parse(mutated(edit))


@pytest.mark.parametrize('edit, key', [
    (lambda r: r['geometry'].update(l1_m='long'), 'geometry.l1_m'),
    (lambda r: r['geometry'].update(t1_m=True), 'geometry.t1_m'),
    (lambda r: r['board'].update(center_m=[0.1, 0.2]), 'board.center_m'),
    (lambda r: r['dynamixel'].update(position_units=1024.5), 'dynamixel.position_units'),
    (set_joint('r_elbow', id='7'), 'joints[6](r_elbow).id'),
    (set_joint('mouth', model=12), 'joints[3](mouth).model'),
    (lambda r: r['dh']['right'][2].update(a_m='l9_m'), 'dh.right[2].a_m'),
    (lambda r: r['dh']['right'][2].update(a_m=[1]), 'dh.right[2].a_m'),
    (lambda r: r.update(servo_models=[1, 2]), 'betty.servo_models'),
    (lambda r: r['poses']['home'].update(r_elbow='bent'), 'poses.home.r_elbow'),
    (lambda r: r['geometry'].update(l0_m=float('nan')), 'geometry.l0_m'),
    (lambda r: r['geometry'].update(l0_m=-0.1), 'geometry.l0_m'),
])
def test_wrong_type_or_value_is_named(edit, key):
    with pytest.raises(ModelError, match=re.escape(key)):
        parse(mutated(edit))


def test_first_bad_section_is_the_one_named():
    def edit(raw):
        raw['camera'].pop('fovy_rad')
        raw['poses']['home'].update(r_wrist=0.0)
        raw['geometry'].pop('l1_m')
    with pytest.raises(ModelError, match=re.escape('geometry.l1_m')):
        parse(mutated(edit))
    with pytest.raises(ModelError, match=re.escape('dh.left[2].d_m')):
        parse(mutated(lambda r: r['dh']['left'][2].update(d_m=False)))


def test_parse_keeps_every_section():
    again = parse(copy.deepcopy(M.raw), M.path)
    for field in ('l0_m', 'l1_m', 't0_m', 't1_m', 'dh', 'servo_models', 'dynamixel', 'joints',
                  'poses', 'body', 'board', 'drawing_area', 'camera'):
        assert getattr(again, field) == getattr(M, field), field
    assert again.dh['left'][1] == M.dh['left'][1] and again.dh['left'][1].a_m == M.l0_m


def test_limit_min_above_max_is_named():
    with pytest.raises(ModelError, match=re.escape('joints[5](r_shoulder_lateral).min_rad')):
        parse(mutated(set_joint('r_shoulder_lateral', min_rad=1.0, max_rad=0.5)))


@pytest.mark.parametrize('edit, key', [
    (set_joint('r_elbow', min_rad=-3.7), 'joints[6](r_elbow).min_rad/max_rad'),
    (set_joint('r_elbow', direction=2), 'joints[6](r_elbow).direction'),
    (set_joint('r_elbow', id=12), 'joints: servo ids'),
    (set_joint('head_tilt', name='head_pan'), 'duplicate joint names'),
    (set_joint('r_elbow', model='MX-28'), 'joints[6](r_elbow).model'),
    (lambda r: r['poses']['home'].update(r_elbow=0.5), 'poses.home.r_elbow'),
    (lambda r: r['poses']['home'].update(r_wrist=0.0), 'poses.home.r_wrist'),
    (lambda r: r['dh']['right'][0].update(joint='r_wrist'), 'dh.right[0].joint'),
    (lambda r: r['drawing_area'].update(width_m=0.5), 'drawing_area.x_start_m/width_m'),
    (lambda r: r['drawing_area'].update(z_end_m=0.2), 'drawing_area.z_end_m/height_m'),
])
def test_inconsistent_value_is_named(edit, key):
    with pytest.raises(ModelError, match=re.escape(key)):
        parse(mutated(edit))


def test_bad_file_is_named(tmp_path):
    with pytest.raises(ModelError, match='cannot read'):
        load(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('geometry: [unclosed\n')
    with pytest.raises(ModelError, match='not valid YAML'):
        load(bad)
    bad.write_text('- a list\n')
    with pytest.raises(ModelError, match='top level must be a mapping'):
        load(bad)
    good = tmp_path / 'good.yaml'
    good.write_text(yaml.safe_dump(M.raw))
    assert load(good).joint_names == M.joint_names


def test_t0_may_be_zero_or_negative():
    assert parse(mutated(lambda r: r['geometry'].update(t0_m=0.0))).t0_m == 0.0


# -- servo units ----------------------------------------------------------------------------
def test_rad_position_round_trip():
    rng = np.random.default_rng(0)
    lim = M.limits_rad()
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(1000, 10))
    pos = M.rad_to_position(q)
    np.testing.assert_allclose(M.position_to_rad(pos), q, atol=1e-12)
    pos_int = rng.integers(0, 1024, size=(1000, 10))
    np.testing.assert_allclose(M.rad_to_position(M.position_to_rad(pos_int)), pos_int,
                               atol=1e-9)
    # within the limits every joint stays inside the servo's 0..1023
    corners = M.rad_to_position(lim.T)
    assert corners.min() >= -1e-9 and corners.max() <= 1023 + 1e-9


def test_units_know_centre_direction_and_resolution():
    unit = M.dynamixel.position_unit_rad
    assert unit == pytest.approx(math.radians(300) / 1024)
    offsets = np.array([j.zero_offset_rad for j in M.joints])
    np.testing.assert_allclose(M.rad_to_position(offsets), 512)
    step = M.rad_to_position(offsets + unit) - 512
    np.testing.assert_allclose(step, [j.direction for j in M.joints])
    names = ['l_elbow', 'r_elbow']       # a subset, in any order
    q = np.array([-1.0 + 10 * unit, -1.0 + 10 * unit])
    np.testing.assert_allclose(M.rad_to_position(q, names), [502, 522])
    np.testing.assert_allclose(M.position_to_rad([502, 522], names), q)


def test_drawing_area_mapping_is_eq_14_15():
    a, s = M.drawing_area, M.shoulder_offset_m('right')
    w, h = 640, 480
    p = M.image_to_sheet_m([0, w, 320], [0, h, 240], w, h)
    np.testing.assert_allclose(p[0], [s[0] + a.x_start_m, M.board.top_y_m, s[2] - a.z_end_m])
    np.testing.assert_allclose(p[1] - p[0], [a.width_m, 0, a.height_m])
    np.testing.assert_allclose(p[2], 0.5 * (p[0] + p[1]))
    up = M.drawing_area_corners_m(lift_m=M.board.pen_lift_m)
    np.testing.assert_allclose(up[:, 1], M.board.top_y_m + M.board.pen_lift_m)
    assert a.width_m >= 0.1 and a.height_m >= 0.1          # DESIGN: at least 100 x 100 mm


def test_unknown_names_are_reported_with_the_choices():
    with pytest.raises(KeyError, match='known'):
        M.joint('r_wrist')
    with pytest.raises(KeyError, match='known'):
        M.pose('wave')
    with pytest.raises(ValueError, match='arm'):
        M.arm_joint_names('middle')
