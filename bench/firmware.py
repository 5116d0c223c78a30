"""Firmware timings in simulated ATmega128 cycles (16 MHz), on the simavr harness.

    .venv/bin/python bench/firmware.py [--elf ELF] [--seconds S] [--switch-vector N]

Measures, side by side with the anchors of issue 5:
  * context switch: tick-ISR entry -> the next task's first instruction (switch log),
    against the floor measured in the same run (the harness self-test's full-save ISR),
    Mark3 on a 16 MHz AVR (192-200 cycles), FreeRTOS's AVR full save (~132 cycles of
    push/pop alone), the ~170-cycle floor and the 180-cycle target;
  * SYNC_WRITE arrival (last frame byte readable in UDR1) -> first bus byte out of UDR0;
  * torque-report latency (the firmware's own figure, and the harness's: first READ_DATA
    of the round on the bus -> first report byte into UDR1), jitter and report period at
    fixed 10, 100 and 1000 Hz ticks (KERNEL frame 0x05);
  * the PID's settling time: adaptive mode from power-up, until the reported latency stays
    inside +-10 % of the PID set point.
Prints a table and writes bench/results/firmware.json. simavr charges no cycles for the
interrupt response, so switch costs are given as simavr's count + 4 (the hardware's
4-cycle response); simavr's UART byte is 11 bits (187 us at 57 600 baud, not 173.6 us).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import pathlib
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'tests'))
sys.path.insert(0, str(REPO / 'firmware' / 'tools'))
from serial import SerialException  # noqa: E402
import simavr_harness  # noqa: E402

from betty_bridge import protocol  # noqa: E402

RESULTS = REPO / 'bench' / 'results' / 'firmware.json'
F_CPU_HZ = simavr_harness.F_CPU_HZ
INTERRUPT_RESPONSE_CYCLES = 4
ANCHORS = {
    'mark3_avr_switch_cycles': [192, 200],
    'freertos_avr_push_pop_cycles': 132,
    'full_save_floor_cycles': 170,
    'target_switch_cycles': 180,
}
# ATmega128 timer interrupt vectors a tick may use (datasheet Table 23)
TIMER_VECTORS = {9: 'TIMER2_COMP', 10: 'TIMER2_OVF', 12: 'TIMER1_COMPA',
                 13: 'TIMER1_COMPB', 14: 'TIMER1_OVF', 15: 'TIMER0_COMP', 16: 'TIMER0_OVF',
                 24: 'TIMER1_COMPC', 26: 'TIMER3_COMPA', 27: 'TIMER3_COMPB',
                 28: 'TIMER3_COMPC', 29: 'TIMER3_OVF'}
COMPARE_VECTORS = (9, 12, 13, 15, 24, 26, 27, 28)
SELFTEST_VECTOR = 12
READ_DATA = 0x02
SERVO_COUNT = 10
DEFAULT_SECONDS = {10: 12.0, 100: 4.0, 1000: 2.0}
# simulated time between one SYNC_WRITE reaching the bus and the next being sent
SYNC_GAP_S = {10: 1.0, 100: 0.2, 1000: 0.05}
SYNC_WRITE = 0x83


def stats(values) -> dict:
    values = list(values)
    if not values:
        return {'n': 0}
    return {'n': len(values), 'min': min(values), 'median': statistics.median(values),
            'mean': statistics.fmean(values), 'max': max(values),
            'stdev': statistics.pstdev(values)}


def timer_vectors_in(elf: pathlib.Path) -> list:
    """Timer vectors the .elf has an ISR for (avr-nm: __vector_N symbols)."""
    nm = shutil.which('avr-nm')
    if not nm:
        return []
    out = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout
    symbols = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3:
            symbols[parts[2]] = parts[0]
    unused = symbols.get('__bad_interrupt')   # avr-libc aliases every unused vector to it
    found = {int(m.group(1)) for name, addr in symbols.items()
             if (m := re.fullmatch(r'__vector_(\d+)', name)) and addr != unused}
    return sorted(found & set(TIMER_VECTORS))


def decode_pc_log(rows):
    """PC-log rows -> (frames to the firmware, frames to the PC), each as
    [(cycle of the frame's first byte, cycle of its last byte, frame)]."""
    out = {}
    for direction, accept in (('pc>fw', protocol.TO_FIRMWARE), ('fw>pc', protocol.TO_PC)):
        decoder = protocol.StreamDecoder(accept)
        frames = []
        cycles = []
        for cycle, d, byte in rows:
            if d != direction:
                continue
            cycles.append(cycle)
            for frame, raw in decoder.feed_raw(bytes([byte])):
                frames.append((cycles[-len(raw)], cycle, frame))
        out[direction] = frames
    return out['pc>fw'], out['fw>pc']


def switch_costs(switch_log, after_cycle=0) -> list:
    """Hardware-equivalent cycles of traced ISRs that handed the CPU to another task."""
    return [s['cycles'] + INTERRUPT_RESPONSE_CYCLES
            for s in simavr_harness.read_switch_log(switch_log)
            if s['switched'] and not s['nested'] and s['entry'] >= after_cycle]


def measure_floor(workdir: pathlib.Path) -> dict:
    """The self-test program's full-save ISR: the floor, measured in this run."""
    elf = simavr_harness.SELFTEST_ECHO_ELF
    if simavr_harness.missing(elf):
        return {'error': simavr_harness.missing(elf)}
    log = workdir / 'floor_switch.log'
    sim = simavr_harness.SimavrHarness(elf, realtime=False, time_limit_s=0.02,
                                       switch_vector=SELFTEST_VECTOR, switch_log=log)
    sim.start()
    sim.wait(30)
    costs = [s['cycles'] + INTERRUPT_RESPONSE_CYCLES
             for s in simavr_harness.read_switch_log(log) if not s['nested']]
    return stats(costs)


def sync_positions(k: int) -> list:
    """Goals of the k-th SYNC_WRITE: servo 1 (head pan, 239..785) unique per frame."""
    return [300 + (7 * k) % 400] + [512] * (SERVO_COUNT - 1)


def on_bus(sim, bus_log, goal1) -> bool:
    """Has a bus SYNC_WRITE carried servo 1's goal `goal1` yet?"""
    sim.flush_logs()
    for p in simavr_harness.read_bus_log(bus_log):
        if (p.direction == 'fw>bus' and len(p.data) >= 10 and p.data[4] == SYNC_WRITE
                and p.data[8] | (p.data[9] << 8) == goal1):
            return True
    return False


def run_fixed_rate(elf, rate_hz, seconds, vector, workdir: pathlib.Path) -> dict:
    """One harness run at a fixed tick: switches, SYNC_WRITE path, torque reports."""
    bus_log = workdir / f'bus_{rate_hz}.log'
    pc_log = workdir / f'pc_{rate_hz}.log'
    sw_log = workdir / f'switch_{rate_hz}.log'
    sim = simavr_harness.SimavrHarness(
        elf, realtime=False, time_limit_s=seconds, bus_log=bus_log, pc_log=pc_log,
        switch_log=sw_log if vector else None, switch_vector=vector)
    sim.start()
    with sim.serial(timeout=0.02) as port:
        port.write(protocol.encode_kernel(protocol.KERNEL_MODE_FIXED, rate_hz))
        k = 0
        # one SYNC_WRITE in flight: the next goes out once the last reached the bus (or
        # after 2 s of wall time) and SYNC_GAP_S of simulated time passed, so the figure is
        # the latency, not a queue's backlog, and the torque rounds keep running
        gap_cycles = int(SYNC_GAP_S.get(rate_hz, 0.2) * F_CPU_HZ)
        while sim.alive:
            try:
                port.write(protocol.encode_sync_write_full(sync_positions(k), 300))
                deadline = time.monotonic() + 2.0
                while sim.alive and time.monotonic() < deadline:
                    port.read(4096)  # drain: the reports are decoded from the PC log
                    if on_bus(sim, bus_log, sync_positions(k)[0]):
                        break
                resume = sim.cycle() + gap_cycles
                while sim.alive and sim.cycle() < resume:
                    port.read(4096)
            except (OSError, SerialException, simavr_harness.HarnessError):
                break            # the harness reached its time limit and closed the pty
            k += 1
    sim.wait(30)

    rows = simavr_harness.read_pc_log(pc_log)
    to_fw, to_pc = decode_pc_log(rows)
    reports = [(c0, c1, f) for c0, c1, f in to_pc if isinstance(f, protocol.TorqueReport)]
    at_rate = [r for r in reports if r[2].tick_hz == rate_hz]
    if not at_rate:
        seen = sorted({r[2].tick_hz for r in reports})
        return {'rate_hz': rate_hz, 'error': f'no report at {rate_hz} Hz (saw {seen})',
                'reports': len(reports)}
    # the rate holds from the KERNEL frame on
    t0 = next((last for _, last, f in to_fw if isinstance(f, protocol.KernelCommand)),
              at_rate[0][0])
    bus = simavr_harness.read_bus_log(bus_log)
    sent = [p for p in bus if p.direction == 'fw>bus' and len(p.data) > 4]

    # SYNC_WRITE arrival (last byte readable) -> first byte of the bus SYNC_WRITE carrying
    # it, matched by servo 1's goal (unique per frame); frames overtaken by a newer one
    # before the servo thread took them never reach the bus and are counted apart
    pc_syncs = [(last, f.positions[0]) for _, last, f in to_fw
                if isinstance(f, protocol.SyncWrite) and last >= t0]
    sync_lat = []
    for p in sent:
        if p.data[4] != SYNC_WRITE or len(p.data) < 10:
            continue
        goal1 = p.data[8] | (p.data[9] << 8)
        match = [last for last, g in pc_syncs if g == goal1 and last <= p.start_cycle]
        if match:
            sync_lat.append(p.start_cycle - match[-1])

    # torque rounds: READ_DATA of servo 1 opening the round whose READ_DATA of servo 10
    # came last before the report -> the report's first byte into UDR1
    reads = [(p.start_cycle, p.data[2]) for p in sent if p.data[4] == READ_DATA]
    harness_lat = []
    for c0, _, _ in at_rate:
        last10 = [c for c, i in reads if i == SERVO_COUNT and c <= c0]
        if not last10:
            continue
        first1 = [c for c, i in reads if i == 1 and c <= last10[-1]]
        if first1:
            harness_lat.append((c0 - first1[-1]) / F_CPU_HZ * 1e6)
    fw_lat = [f.latency_us for _, _, f in at_rate]
    starts = [c0 for c0, _, _ in at_rate]
    periods_ms = [(b - a) / F_CPU_HZ * 1e3 for a, b in zip(starts, starts[1:])]
    result = {
        'rate_hz': rate_hz,
        'sim_seconds': seconds,
        'reports': len(at_rate),
        'latency_us_firmware': stats(fw_lat),
        'jitter_us_firmware': stats(abs(b - a) for a, b in zip(fw_lat, fw_lat[1:])),
        'latency_us_harness': stats(harness_lat),
        'jitter_us_harness': stats(abs(b - a) for a, b in zip(harness_lat, harness_lat[1:])),
        'report_period_ms': stats(periods_ms),
        'sync_gap_s': SYNC_GAP_S.get(rate_hz, 0.2),
        'sync_frames_sent': len(pc_syncs),
        'sync_frames_on_bus': len(sync_lat),
        'sync_write_to_bus_cycles': stats(sync_lat),
        'sync_write_to_bus_us': stats(c / F_CPU_HZ * 1e6 for c in sync_lat),
    }
    if vector:
        result['switch_cycles'] = stats(switch_costs(sw_log, t0))
    return result


def run_settling(elf, seconds, workdir: pathlib.Path) -> dict:
    """Adaptive mode from power-up: when does the latency settle at the PID set point?"""
    from betty_sim import pid as firmware_pid
    try:      # the firmware's own PID (host build), through the twin's binding
        setpoint_us = firmware_pid.Pid.load(
            REPO / 'build' / 'firmware-host' / 'libbetty_pid.so').setpoint_us
    except (firmware_pid.PidUnavailable, OSError, ValueError) as exc:
        return {'error': f'PID set point unknown: {exc}'}
    pc_log = workdir / 'pc_settle.log'
    sim = simavr_harness.SimavrHarness(elf, realtime=False, time_limit_s=seconds,
                                       pc_log=pc_log)
    sim.start()
    with sim.serial(timeout=0.05) as port:
        while sim.alive:
            try:
                port.read(4096)
            except (OSError, SerialException):
                break
    sim.wait(30)
    _, to_pc = decode_pc_log(simavr_harness.read_pc_log(pc_log))
    reports = [(c0, f) for c0, _, f in to_pc if isinstance(f, protocol.TorqueReport)]
    if not reports:
        return {'setpoint_us': setpoint_us, 'error': 'no torque report'}
    band = 0.10 * setpoint_us
    settled_at = None
    for k, (c0, _) in enumerate(reports):
        if all(abs(f.latency_us - setpoint_us) <= band for _, f in reports[k:]):
            settled_at = c0
            break
    tail = [f for _, f in reports[len(reports) // 2:]]
    return {
        'setpoint_us': setpoint_us,
        'band_us': band,
        'sim_seconds': seconds,
        'reports': len(reports),
        'settling_time_s': None if settled_at is None else settled_at / F_CPU_HZ,
        'first_tick_hz': reports[0][1].tick_hz,
        'final_tick_hz': reports[-1][1].tick_hz,
        'final_latency_us': reports[-1][1].latency_us,
        'second_half_latency_us': stats(f.latency_us for f in tail),
        'second_half_tick_hz': stats(f.tick_hz for f in tail),
        'trace': [(round(c0 / F_CPU_HZ, 4), f.latency_us, f.tick_hz) for c0, f in reports],
    }


def fmt(s: dict, key='median', scale=1.0, digits=0) -> str:
    if not s or s.get('n', 0) == 0:
        return '-'
    return f'{s[key] * scale:.{digits}f}'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--elf', type=pathlib.Path, default=simavr_harness.FIRMWARE_ELF)
    ap.add_argument('--seconds', type=float, default=None,
                    help='simulated seconds per fixed-rate run (default: 12 s at 10 Hz, '
                         '4 s at 100 Hz, 2 s at 1000 Hz: about a dozen torque rounds or more)')
    ap.add_argument('--settle-seconds', type=float, default=8.0)
    ap.add_argument('--switch-vector', type=int, default=None,
                    help='the tick ISR vector (default: the one timer ISR in the .elf)')
    ap.add_argument('--rates', default='10,100,1000')
    args = ap.parse_args(argv)
    reason = simavr_harness.missing(args.elf)
    if reason:
        print(f'bench/firmware.py: {reason}', file=sys.stderr)
        return 2
    vector = args.switch_vector
    if vector is None:
        found = timer_vectors_in(args.elf)
        compare = [v for v in found if v in COMPARE_VECTORS]   # a tick is a compare match
        if len(found) == 1 or len(compare) == 1:
            vector = compare[0] if len(compare) == 1 else found[0]
        else:
            print(f'bench/firmware.py: timer ISRs in {args.elf}: '
                  f'{[TIMER_VECTORS[v] for v in found]}; give --switch-vector N; '
                  f'switch costs not measured', file=sys.stderr)
    rates = [int(r) for r in args.rates.split(',')]
    started = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        work = pathlib.Path(tmp)
        floor = measure_floor(work)
        runs = [run_fixed_rate(args.elf, r, args.seconds or DEFAULT_SECONDS.get(r, 3.0),
                               vector, work) for r in rates]
        settling = run_settling(args.elf, args.settle_seconds, work)
    result = {
        'elf': str(args.elf),
        'elf_sha256': hashlib.sha256(args.elf.read_bytes()).hexdigest(),
        'switch_vector': vector,
        'switch_vector_name': TIMER_VECTORS.get(vector),
        'anchors': ANCHORS,
        'floor_switch_cycles_measured': floor,
        'fixed_rate_runs': runs,
        'pid_settling': settling,
        'wall_seconds': round(time.monotonic() - started, 1),
        'notes': ('cycles = simavr count + 4 (interrupt response); simavr UART byte = 11 '
                  'bit times; latencies in simulated microseconds'),
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + '\n')

    print(f'Betty firmware on simavr (ATmega128, 16 MHz), {args.elf.name}, tick ISR '
          f'{TIMER_VECTORS.get(vector, "?")}')
    print()
    print('context switch, ISR entry -> next task [cycles]   median   min   max     n')
    print(f'  this firmware (tick {rates[-1]} Hz run)           '
          f'{fmt(runs[-1].get("switch_cycles", {})):>6} '
          f'{fmt(runs[-1].get("switch_cycles", {}), "min"):>5} '
          f'{fmt(runs[-1].get("switch_cycles", {}), "max"):>5} '
          f'{runs[-1].get("switch_cycles", {}).get("n", 0):>5}')
    print(f'  floor, measured (full save, no pick)          {fmt(floor):>6} '
          f'{fmt(floor, "min"):>5} {fmt(floor, "max"):>5} {floor.get("n", 0):>5}')
    print('  anchor: Mark3, 16 MHz AVR                    192-200')
    print('  anchor: FreeRTOS AVR push/pop alone             ~132')
    print('  anchor: full-save floor                         ~170')
    print('  target                                         <=180')
    print()
    print('tick  reports  latency us (fw)  jitter us (fw)  latency us (harness)  '
          'period ms  SYNC_WRITE->bus us')
    print('  Hz            median    max    mean    max     median     jitter   median   '
          'median    max')
    for r in runs:
        if 'error' in r:
            print(f'{r["rate_hz"]:>4}  {r["error"]}')
            continue
        print(f'{r["rate_hz"]:>4}  {r["reports"]:>7}  '
              f'{fmt(r["latency_us_firmware"]):>7} {fmt(r["latency_us_firmware"], "max"):>6}  '
              f'{fmt(r["jitter_us_firmware"], "mean"):>6} '
              f'{fmt(r["jitter_us_firmware"], "max"):>6}  '
              f'{fmt(r["latency_us_harness"]):>9}  {fmt(r["jitter_us_harness"], "mean"):>9}  '
              f'{fmt(r["report_period_ms"], digits=2):>7}  '
              f'{fmt(r["sync_write_to_bus_us"]):>7} {fmt(r["sync_write_to_bus_us"], "max"):>6}')
    print()
    if 'error' in settling:
        print(f'PID settling: {settling["error"]}')
    else:
        t = settling['settling_time_s']
        when = (f'not settled in {settling["sim_seconds"]:.1f} s' if t is None
                else f'{t:.3f} s')
        print(f'PID settling (adaptive from power-up, set point {settling["setpoint_us"]} us '
              f'+-10 %): {when}; tick {settling["first_tick_hz"]} -> '
              f'{settling["final_tick_hz"]} Hz, final latency {settling["final_latency_us"]} us')
    print(f'\nwrote {RESULTS.relative_to(REPO)} ({result["wall_seconds"]} s wall)')
    failed = [f'{r["rate_hz"]} Hz: {r["error"]}' for r in runs if 'error' in r]
    failed += [f'PID settling: {settling["error"]}'] if 'error' in settling else []
    if failed:           # a section that could not run is a failed bench, not a footnote
        print('bench/firmware.py: sections that did not run: ' + '; '.join(failed),
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
