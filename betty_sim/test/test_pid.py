"""The firmware PID through ctypes (skipped only when libbetty_pid.so is not built)."""
import pytest

from betty_sim import pid as firmware_pid

built = pytest.mark.skipif(not firmware_pid.library_path().exists(),
                           reason=f'not built: {firmware_pid.library_path()} (make firmware-host)')


@built
def test_loads_the_boot_configuration_and_starts_bumpless():
    p = firmware_pid.Pid.load(start_hz=10)
    assert p.config.setpoint_us > 0 and p.config.min_hz <= 10 <= p.config.max_hz
    assert p.output_hz == 10
    assert p.state.updates == 0


@built
def test_a_latency_above_the_set_point_speeds_the_tick_up():
    p = firmware_pid.Pid.load(start_hz=100)
    hz = [p.update(5 * p.setpoint_us, 0) for _ in range(5)]
    assert hz[0] > 100 and hz == sorted(hz)
    q = firmware_pid.Pid.load(start_hz=1000)
    assert q.update(p.setpoint_us // 5, 0) < 1000
    assert q.state.updates == 1


@built
def test_output_stays_in_bounds_and_reset_restarts():
    p = firmware_pid.Pid.load(start_hz=10)
    for _ in range(200):
        hz = p.update(10_000_000, 0)
    assert hz == p.config.max_hz
    p.reset(50)
    assert p.output_hz == 50 and p.state.updates == 0


@built
def test_a_bad_configuration_is_refused_naming_the_rule():
    cfg = firmware_pid.PidConfig()
    firmware_pid.Pid.load().describe(cfg)
    cfg.setpoint_us = 0
    with pytest.raises(ValueError, match='setpoint_us must be > 0'):
        firmware_pid.Pid.load(config=cfg)


def test_a_missing_library_names_the_path_and_the_build(tmp_path):
    with pytest.raises(firmware_pid.PidUnavailable, match='make firmware-host'):
        firmware_pid.Pid.load(tmp_path / 'libbetty_pid.so')
