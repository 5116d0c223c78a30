"""The kernel timing model: known schedules, the bus, the PC stream, the closed loop."""
import dataclasses

import numpy as np
import pytest

from betty_sim import kernel_timing as kt
from betty_sim import pid as firmware_pid

QUIET = kt.KernelParams(pc_frame_period_s=0.0)


def latencies(rate_hz, seconds, params=QUIET, pid=None):
    m = kt.KernelModel(rate_hz, params, pid=pid, history=100000)
    return m, [r.latency_us for r in m.advance_to(seconds)]


def test_tick_periods_are_the_timer_counts():
    assert kt.tick_period_s(1000) == pytest.approx(1e-3)
    assert kt.tick_period_s(3) == pytest.approx(0.1)            # clamped to 10 Hz
    assert kt.tick_period_s(5000) == pytest.approx(0.5e-3)      # clamped to 2000 Hz
    assert kt.tick_period_s(300) == pytest.approx(833 * 4e-6)   # whole 4 us counts


def test_one_read_per_tick_when_the_answer_fits_in_a_tick():
    # 700 us on the wire per servo: at 100 Hz each READ_DATA waits one tick for its answer,
    # ten servos ~ ten ticks, less the CPU time that closes a round
    p = QUIET
    assert p.byte_s(p.bus_baud) * 20 + p.return_delay_s == pytest.approx(700e-6)
    _, lat = latencies(100, 1.0)
    assert len(lat) >= 8
    assert np.median(lat[1:]) == pytest.approx(100_000, rel=0.01)
    _, lat = latencies(500, 0.5)
    assert np.median(lat[1:]) == pytest.approx(20_000, rel=0.02)


def test_two_ticks_per_read_when_the_answer_is_longer_than_a_tick():
    _, lat = latencies(2000, 0.3)                # 0.5 ms ticks < 0.7 ms per answer
    assert np.median(lat[1:]) > 0.95 * 20 * 500
    assert np.median(lat[1:]) < 1.1 * 22 * 500


def test_slower_bytes_under_simavr_timing():
    p = kt.simavr_params(pc_frame_period_s=0.0)
    assert p.byte_s(p.pc_baud) == pytest.approx(11 / 57600)
    assert p.byte_s(p.bus_baud) * 20 + p.return_delay_s == pytest.approx(720e-6)


def test_the_idle_task_keeps_its_slice_and_the_reports_come_in_order():
    m, lat = latencies(10, 3.5)
    assert len(lat) == 3 and all(abs(x - 1_000_000) < 1000 for x in lat[1:])
    t = [r.t_s for r in m.reports]
    assert t == sorted(t)
    assert m.stats()['report_rate_hz'] == pytest.approx(1.0, rel=0.01)


def test_a_streaming_pc_starts_after_the_first_report():
    m = kt.KernelModel(100, kt.KernelParams(pc_frame_period_s=0.02), history=1000)
    m.advance_to(0.08)                           # the first round closes at ~0.1 s
    assert m.count == 0 and m.frames_arrived == 0
    m.advance_to(2.0)
    assert m.frames_arrived > 0 and m.goals_applied > 0
    first = m.reports[0].t_s
    assert first > 0.08
    # the servo task holds the bus for its SYNC_WRITEs: more time between reports
    quiet_m, _ = latencies(100, 2.0)
    assert m.stats()['report_rate_hz'] <= quiet_m.stats()['report_rate_hz'] + 1e-9


def test_jitter_is_the_change_of_latency():
    m, lat = latencies(1000, 0.5)
    jit = [r.jitter_us for r in m.reports]
    assert jit[0] == 0
    np.testing.assert_array_equal(jit[1:], np.abs(np.diff(lat)))


class StepPid:
    """A test double of the PID: a fixed tick after the first report."""

    def __init__(self, hz):
        self.hz = hz
        self.calls = []

    def reset(self, start_hz):
        self.calls.clear()

    def update(self, latency_us, jitter_us):
        self.calls.append((latency_us, jitter_us))
        return self.hz


def test_the_pid_output_sets_the_tick_of_the_next_round():
    pid = StepPid(1000)
    m = kt.KernelModel(10, QUIET, pid=pid, history=1000)
    reps = m.advance_to(1.5)
    assert reps[0].tick_hz == 10 and m.tick_hz == 1000
    assert pid.calls[0][0] == reps[0].latency_us
    assert reps[-1].tick_hz == 1000 and reps[-1].latency_us < 15_000


@pytest.mark.skipif(not firmware_pid.library_path().exists(),
                    reason=f'firmware PID not built: {firmware_pid.library_path()}')
def test_the_firmware_pid_settles_the_latency_on_its_set_point():
    pid = firmware_pid.Pid.load()
    m = kt.KernelModel(10, kt.KernelParams(), pid=pid, history=1000)
    m.advance_to(20.0)
    last = [r.latency_us for r in list(m.reports)[-50:]]
    assert np.mean(last) == pytest.approx(pid.setpoint_us, rel=0.1)
    assert 10 < m.tick_hz < 2000


def test_a_bad_rate_is_refused():
    with pytest.raises(ValueError, match='tick_hz'):
        kt.KernelModel(0.0)
    with pytest.raises(ValueError, match='tick_hz'):
        kt.KernelModel(float('nan'))
    assert dataclasses.replace(QUIET, n_servos=3).n_servos == 3
