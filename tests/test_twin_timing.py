"""The twin's kernel timing model against the real firmware on the simavr harness.

The AVR firmware runs on the simulated ATmega128 at fixed ticks of 10 to 2000 Hz (a
KERNEL frame on the PC link); the torque-report latency it measures with its own timer is
compared with the latency betty_sim.kernel_timing predicts at the same ticks, under simavr's
UART timing (11 bits a byte). No SYNC_WRITE is streamed in either, so both measure the
torque rounds alone. Target: the model within 20 % of the harness at every rate.
Skipped (with the reason) only when the harness or the AVR firmware is not built.
"""
import pathlib
import sys

import numpy as np

from betty_bridge import protocol
from betty_sim import kernel_timing

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import simavr_harness  # noqa: E402

RATES_S = {10: 4.5, 100: 2.0, 500: 0.8, 1000: 1.0, 2000: 0.6}   # tick [Hz] -> simulated s
TARGET = 0.20

pytestmark = simavr_harness.sil_mark()


def firmware_latencies(rate_hz: int, seconds: float, workdir: pathlib.Path) -> list:
    """Latencies [us] of the torque reports sent at `rate_hz` in a harness run."""
    from serial import SerialException
    pc_log = workdir / f'pc_{rate_hz}.log'
    sim = simavr_harness.SimavrHarness(realtime=False, time_limit_s=seconds, pc_log=pc_log)
    sim.start()
    try:
        with sim.serial(timeout=0.05) as port:
            port.write(protocol.encode_kernel(protocol.KERNEL_MODE_FIXED, rate_hz))
            while sim.alive:
                try:
                    port.read(4096)
                except (OSError, SerialException, simavr_harness.HarnessError):
                    break
        sim.wait(30)
    finally:
        sim.stop()
    decoder = protocol.StreamDecoder(protocol.TO_PC)
    data = bytes(b for _, d, b in simavr_harness.read_pc_log(pc_log) if d == 'fw>pc')
    reports = [f for f in decoder.feed(data) if isinstance(f, protocol.TorqueReport)]
    return [r.latency_us for r in reports if r.tick_hz == rate_hz]


def model_latencies(rate_hz: int, seconds: float) -> list:
    params = kernel_timing.simavr_params(pc_frame_period_s=0.0)
    model = kernel_timing.KernelModel(rate_hz, params, history=100000)
    return [r.latency_us for r in model.advance_to(seconds)]


def test_model_latency_within_20_percent_of_simavr(tmp_path):
    rows = []
    for rate, seconds in RATES_S.items():
        fw = firmware_latencies(rate, seconds, tmp_path)
        assert len(fw) >= 2, f'{rate} Hz: only {len(fw)} torque reports from the firmware'
        fw = fw[1:]                 # the first round may have started before the KERNEL frame
        model = model_latencies(rate, seconds)
        assert model, f'{rate} Hz: the model closed no round in {seconds} s'
        fw_mean, model_mean = float(np.mean(fw)), float(np.mean(model))
        fw_jit = float(np.mean(np.abs(np.diff(fw)))) if len(fw) > 1 else 0.0
        model_jit = float(np.mean(np.abs(np.diff(model)))) if len(model) > 1 else 0.0
        rows.append((rate, len(fw), fw_mean, model_mean, abs(model_mean - fw_mean) / fw_mean,
                     fw_jit, model_jit))
    print('\ntick Hz  reports  simavr latency us  model latency us  error   '
          'simavr jitter us  model jitter us')
    for rate, n, fw_mean, model_mean, err, fw_jit, model_jit in rows:
        print(f'{rate:7d}  {n:7d}  {fw_mean:17.0f}  {model_mean:16.0f}  {err:6.1%}  '
              f'{fw_jit:16.0f}  {model_jit:15.0f}')
    worst = max(rows, key=lambda r: r[4])
    assert worst[4] <= TARGET, f'{worst[0]} Hz: model off by {worst[4]:.1%} (target 20 %)'
