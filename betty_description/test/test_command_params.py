"""The command parameter table of bridge_node and sim_node: defaults, bounds, the check."""
import dataclasses
import math

import pytest
import yaml

from betty_description import ModelError
from betty_description import command_params as cp
from betty_description import commands
from betty_description import default
from betty_description import load

M = default()


def test_the_table_and_the_settings_hold_the_same_parameters_and_defaults():
    s = cp.CommandSettings()
    assert [f.name for f in dataclasses.fields(s)] == list(cp.PARAMETERS)
    for name, spec in cp.PARAMETERS.items():
        assert getattr(s, name) == spec.default
        assert cp.check_parameter(name, spec.default) == '', name
        assert spec.description
    s.check()


def test_every_default_is_typed_as_its_parameter():
    for name, spec in cp.PARAMETERS.items():
        if spec.choices:
            assert isinstance(spec.default, str) and spec.default in spec.choices, name
        else:
            assert isinstance(spec.default, float), name
            assert math.isfinite(spec.lo) and math.isfinite(spec.hi) and spec.lo < spec.hi


def test_rate_hz_default_is_the_robot_table_s():
    assert cp.PARAMETERS['rate_hz'].default == M.raw['twin']['bridge_rate_hz'] == 50.0
    assert cp.rate_hz_of(M) == 50.0


@pytest.mark.parametrize('value', [0.0, -1.0, 2000.0, 'fast', None])
def test_a_bad_rate_in_betty_yaml_is_named(tmp_path, value):
    raw = yaml.safe_load(M.path.read_text())
    raw['twin']['bridge_rate_hz'] = value
    path = tmp_path / 'betty.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ModelError, match=r'twin\.bridge_rate_hz'):
        cp.rate_hz_of(load(path))


def test_choices_are_the_command_path_s():
    assert cp.PARAMETERS['protocol'].choices == commands.PROTOCOLS
    assert cp.PARAMETERS['on_invalid'].choices == commands.POLICIES
    assert cp.PARAMETERS['protocol'].constraints == "one of 'paper8', 'full10'"


@pytest.mark.parametrize('name, good, bad', [
    ('protocol', ['paper8', 'full10'], ['paper9', '', 8]),
    ('on_invalid', ['reject', 'clamp'], ['ignore']),
    ('rate_hz', [1e-3, 50.0, 1000.0], [0.0, -5.0, 1000.5, math.inf, math.nan, True, '50']),
    ('speed_margin', [1.0, 1.5, 10.0], [0.99, 0.0, 10.5]),
    ('moving_speed_rad_s', [0.0, 2.0, 12.0], [-0.1, 12.5, math.nan]),
    ('min_speed_rad_s', [1e-6, 0.3], [0.0, -1.0]),
    ('command_speed_rad_s', [0.01, 12.0], [0.0, 13.0]),
    ('jump_tolerance_rad', [0.0, 0.02, 0.1], [-0.01, 0.2, math.inf]),
])
def test_bounds(name, good, bad):
    for v in good:
        assert cp.check_parameter(name, v) == '', (name, v)
    for v in bad:
        reason = cp.check_parameter(name, v)
        assert reason.startswith(f'{name} must be') and repr(v) in reason, (name, v)


def test_bounds_as_text():
    assert cp.PARAMETERS['rate_hz'].constraints == '(0, 1000]'
    assert cp.PARAMETERS['speed_margin'].constraints == '[1, 10]'
    assert cp.check_parameter('speed_margin', 0.5) == \
        'speed_margin must be a number in [1, 10], got 0.5'


def test_other_names_are_not_the_table_s_to_check():
    assert cp.check_parameter('port', '/dev/ttyUSB0') == ''
    with pytest.raises(ValueError, match='min_speed_rad_s'):
        cp.CommandSettings(min_speed_rad_s=0.0).check()
