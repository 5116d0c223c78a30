"""Bench: bridge_node against the real firmware in simavr, next to the PC link's limit.

    .venv/bin/python bench/bridge.py [--duration-s 3] [--out bench/results/bridge.json]

Measures, for both SYNC_WRITE forms (paper8: 14 bytes, full10: 25 bytes):

* rate: bridge_node asked for far more than the link carries (rate_hz 1000); the achieved
  rate is the Dynamixel SYNC_WRITEs the firmware puts on the bus per simulated second, read
  from the harness's bus log, and the frames bridge_node wrote per wall second. Anchor: the
  link's physical limit, bytes x 10 bits / 57 600 baud (2.43 ms, 411 frames/s for 14 bytes;
  4.34 ms, 230 frames/s for 25), and the simavr limit: simavr times a byte as 11 bits, at
  the UBRR 16 the firmware sets (58 824 baud) 2 992 cycles = 187 us, measured here from the
  harness's PC-link log (11 bits at exactly 57 600 baud would be 191 us). Target: at least
  90 % of the link limit.
* latency: /betty/joint_command published (wall clock) -> first byte of the bus SYNC_WRITE
  carrying the new goal (simulated cycles, mapped to the wall clock through the harness's
  `cycle` command; the mapping errs late, so latencies err high). Side by side, the same
  frame written straight into the pty by this script (no ROS, no bridge): the floor of the
  path. Target: median 5 ms or less.

The firmware's tick is held at 1000 Hz through the KERNEL frame (bridge_node parameter
kernel_tick_hz) for the rate and the main latency rows; one latency row leaves the firmware's
PID adaptive (its power-up state) for comparison.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import platform
import statistics
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'tests'))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
import simavr_harness  # noqa: E402

from betty_bridge import protocol  # noqa: E402
from betty_bridge import units  # noqa: E402
from betty_bringup import graph  # noqa: E402
from betty_description import default  # noqa: E402

BAUD = 57600
FRAME_BYTES = {'paper8': 14, 'full10': 25}
BITS_NOMINAL = 10
BITS_SIMAVR_AT_57600 = 11        # the 191 us figure: 11 bits at exactly 57 600 baud
SIMAVR_BYTE_CYCLES = 2992        # (UBRR 16 + 1) x 16 x 11: the harness's byte time
F_CPU = simavr_harness.F_CPU_HZ
M = default()
PAN = M.joint_names.index('head_pan')


def limits(proto, simavr_byte_s):
    """Frame time and frames/s of the nominal link, of 11 bits at 57 600, and of simavr."""
    n = FRAME_BYTES[proto]
    nominal_s = n * BITS_NOMINAL / BAUD
    eleven_s = n * BITS_SIMAVR_AT_57600 / BAUD
    simavr_s = n * simavr_byte_s
    return {'frame_bytes': n, 'nominal_frame_ms': nominal_s * 1e3,
            'nominal_limit_hz': 1.0 / nominal_s,
            'eleven_bit_frame_ms': eleven_s * 1e3, 'eleven_bit_limit_hz': 1.0 / eleven_s,
            'simavr_byte_us': simavr_byte_s * 1e6, 'simavr_frame_ms': simavr_s * 1e3,
            'simavr_limit_hz': 1.0 / simavr_s}


def simavr_byte_s(pc_log):
    """The harness's byte time on the PC link: the smallest gap between arriving bytes."""
    arrivals = [c for c, d, _ in simavr_harness.read_pc_log(pc_log) if d == 'pc>fw']
    gaps = np.diff(arrivals)
    gaps = gaps[gaps > 0]
    if not gaps.size:
        return SIMAVR_BYTE_CYCLES / F_CPU
    return float(np.min(gaps)) / F_CPU


def bus_sync_writes(packets):
    """[(start_cycle, goals (10,))] of the bus SYNC_WRITEs of goal position."""
    out = []
    for p in packets:
        d = p.data
        if (p.direction == 'fw>bus' and not p.note and len(d) == 58 and d[2] == 0xFE
                and d[4] == 0x83 and d[5] == 0x1E):
            out.append((p.start_cycle, [d[8 + 5 * i] | (d[9 + 5 * i] << 8) for i in range(10)]))
    return out


class ClockMap:
    """Simulated cycle -> wall (time.monotonic) through `cycle` queries to the harness."""

    def __init__(self, sim):
        self.sim = sim
        self.samples = []            # (t_sent, t_reply, cycle)

    def sample(self):
        t0 = time.monotonic()
        c = self.sim.cycle()
        t1 = time.monotonic()
        self.samples.append((t0, t1, c))

    def wall(self, cycle):
        """The reply time bounds the cycle's wall time from above: latencies err high."""
        arr = np.array(self.samples, dtype=float)
        k = int(np.argmin(np.abs(arr[:, 2] - cycle)))
        return arr[k, 1] + (cycle - arr[k, 2]) / F_CPU

    def uncertainty_ms(self):
        return float(np.median([(t1 - t0) * 1e3 for t0, t1, _ in self.samples]))


class Probe:
    def __init__(self):
        self.node = rclpy.create_node('bridge_bench_probe')
        self.joint_states = []
        self.node.create_subscription(JointState, '/joint_states', self.joint_states.append, 50)
        self.cmd_pub = self.node.create_publisher(JointState, '/betty/joint_command', 10)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)

    def spin(self, duration_s):
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def wait_for_states(self, timeout_s):
        n = len(self.joint_states)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and len(self.joint_states) < n + 3:
            self.ex.spin_once(timeout_sec=0.05)
        return len(self.joint_states) >= n + 3

    def close(self):
        self.node.destroy_node()


def start_bridge(sim_port, tmp, name, **params):
    # pace writes to the harness's byte time, as one would to a real adapter's
    bits = SIMAVR_BYTE_CYCLES / F_CPU * BAUD
    p = {'port': sim_port, 'bits_per_byte': bits, 'diagnostics_period_s': 0.5}
    p.update(params)
    proc = graph.NodeProcess('betty_bridge', 'bridge_node', params=p, log_dir=tmp / name)
    return proc.start()


def pan_goal(q_rad, proto):
    q = M.pose('home').copy()
    q[PAN] = q_rad
    return protocol.quantize(proto, units.goal_positions(M, q))[PAN]


def measure_rate(sim, probe, tmp, proto, duration_s, bus_log, pc_log):
    bridge = start_bridge(sim.port, tmp, f'rate_{proto}', protocol=proto, rate_hz=1000.0,
                          kernel_tick_hz=1000)
    try:
        if not probe.wait_for_states(30.0):
            raise RuntimeError(f'no /joint_states from bridge_node: {bridge.log_text()[-1500:]}')
        probe.spin(0.5)                                  # settle at the asked rate
        c0 = sim.flush_logs()
        probe.spin(duration_s)
        c1 = sim.flush_logs()
    finally:
        bridge.stop()
    writes = [c for c, _ in bus_sync_writes(simavr_harness.read_bus_log(bus_log)) if c0 <= c < c1]
    bus_hz = len(writes) / ((c1 - c0) / F_CPU)
    pc_bytes = [c for c, d, _ in simavr_harness.read_pc_log(pc_log)
                if d == 'pc>fw' and c0 <= c < c1]
    lim = limits(proto, simavr_byte_s(pc_log))
    return {'protocol': proto, 'asked_hz': 1000.0, 'bus_sync_writes': len(writes),
            'sim_window_s': (c1 - c0) / F_CPU, 'achieved_bus_hz': bus_hz,
            'pc_link_bytes_per_s': len(pc_bytes) / ((c1 - c0) / F_CPU),
            'pct_of_nominal_limit': 100.0 * bus_hz / lim['nominal_limit_hz'],
            'pct_of_simavr_limit': 100.0 * bus_hz / lim['simavr_limit_hz'], **lim}


def measure_latency(sim, probe, tmp, proto, duration_s, bus_log, kernel_tick_hz):
    name = f'latency_{proto}_{kernel_tick_hz or "pid"}'
    bridge = start_bridge(sim.port, tmp, name, protocol=proto, rate_hz=50.0,
                          kernel_tick_hz=kernel_tick_hz, command_speed_rad_s=2.0)
    clock = ClockMap(sim)
    sent = []                                   # (wall time, goal)
    try:
        if not probe.wait_for_states(30.0):
            raise RuntimeError(f'no /joint_states from bridge_node: {bridge.log_text()[-1500:]}')
        probe.spin(0.5)
        targets = (0.15, -0.15)
        end = time.monotonic() + duration_s
        k = 0
        while time.monotonic() < end:
            clock.sample()
            q = targets[k % 2]
            msg = JointState()
            msg.name = ['head_pan']
            msg.position = [q]
            t = time.monotonic()
            probe.cmd_pub.publish(msg)
            sent.append((t, pan_goal(q, proto)))
            k += 1
            probe.spin(0.05 + 0.013 * (k % 5))  # not locked to the 50 Hz stream
            clock.sample()
        sim.flush_logs()
    finally:
        bridge.stop()
    return {'protocol': proto, 'kernel_tick_hz': kernel_tick_hz or 'adaptive (PID)',
            'path': 'joint_command -> bridge_node -> pty -> firmware -> bus',
            **_latencies(sent, clock, bus_log)}


def measure_direct_latency(sim, proto, duration_s, bus_log):
    """The anchor: frames written straight into the pty, write() -> bus first byte."""
    clock = ClockMap(sim)
    sent = []
    with sim.serial(timeout=0.01) as port:
        port.write(protocol.encode_kernel(protocol.KERNEL_MODE_FIXED, 1000))
        time.sleep(0.3)
        targets = (0.15, -0.15)
        end = time.monotonic() + duration_s
        k = 0
        while time.monotonic() < end:
            clock.sample()
            q = M.pose('home').copy()
            q[PAN] = targets[k % 2]
            pos = units.goal_positions(M, q)
            frame = protocol.encode_sync(proto, pos, 100)
            t = time.monotonic()
            port.write(frame)
            sent.append((t, protocol.quantize(proto, pos)[PAN]))
            k += 1
            time.sleep(0.05 + 0.013 * (k % 5))
            port.read(4096)
            clock.sample()
        sim.flush_logs()
    return {'protocol': proto, 'kernel_tick_hz': 1000,
            'path': 'write() into the pty -> firmware -> bus (anchor, no ROS)',
            **_latencies(sent, clock, bus_log)}


def _latencies(sent, clock, bus_log):
    writes = bus_sync_writes(simavr_harness.read_bus_log(bus_log))
    walls = [(clock.wall(c), goals[PAN]) for c, goals in writes]
    lat_ms = []
    missed = 0
    for (t, goal), nxt in zip(sent, sent[1:] + [(float('inf'), None)]):
        hit = next((w for w, g in walls if t < w < nxt[0] + 0.5 and g == goal), None)
        if hit is None:
            missed += 1
        else:
            lat_ms.append((hit - t) * 1e3)
    if not lat_ms:
        return {'commands': len(sent), 'missed': missed}
    return {'commands': len(sent), 'missed': missed,
            'median_ms': statistics.median(lat_ms), 'p90_ms': float(np.percentile(lat_ms, 90)),
            'min_ms': min(lat_ms), 'max_ms': max(lat_ms),
            'clock_map_uncertainty_ms': clock.uncertainty_ms()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration-s', type=float, default=3.0)
    ap.add_argument('--out', default=str(REPO / 'bench' / 'results' / 'bridge.json'))
    args = ap.parse_args(argv)
    reason = simavr_harness.missing()
    if reason:
        print(f'bench/bridge.py: cannot run: {reason}', file=sys.stderr)
        return 2
    rates, lats = [], []
    with tempfile.TemporaryDirectory(prefix='bench_bridge_') as tmpdir:
        tmp = pathlib.Path(tmpdir)
        bus_log = tmp / 'bus.log'
        pc_log = tmp / 'pc.log'
        rclpy.init()
        probe = Probe()
        try:
            with simavr_harness.SimavrHarness(bus_log=bus_log, pc_log=pc_log) as sim:
                for proto in ('paper8', 'full10'):
                    lats.append(measure_direct_latency(sim, proto, args.duration_s, bus_log))
                    lats.append(measure_latency(sim, probe, tmp, proto, args.duration_s,
                                                bus_log, 1000))
                lats.append(measure_latency(sim, probe, tmp, 'paper8', args.duration_s,
                                            bus_log, 0))
                for proto in ('paper8', 'full10'):
                    rates.append(measure_rate(sim, probe, tmp, proto, args.duration_s, bus_log,
                                              pc_log))
                state = sim.state()
        finally:
            probe.close()
            rclpy.shutdown()

    print('\nSYNC_WRITE rate, bridge_node asked for 1000 Hz (firmware tick 1000 Hz)')
    print(f'{"protocol":8} {"bytes":>5} {"bus Hz":>8} {"nominal limit":>14} {"% nominal":>10} '
          f'{"11 bit limit":>13} {"simavr limit":>13} {"% simavr":>9}')
    for r in rates:
        print(f'{r["protocol"]:8} {r["frame_bytes"]:5d} {r["achieved_bus_hz"]:8.1f} '
              f'{r["nominal_limit_hz"]:14.1f} {r["pct_of_nominal_limit"]:9.1f}% '
              f'{r["eleven_bit_limit_hz"]:13.1f} '
              f'{r["simavr_limit_hz"]:13.1f} {r["pct_of_simavr_limit"]:8.1f}%')
    if rates:
        r = rates[0]
        print(f'(byte time: nominal 173.6 us, 11 bits at 57600 {1e6 * 11 / BAUD:.1f} us, '
              f'simavr measured {r["simavr_byte_us"]:.1f} us)')
    wire = {p: limits(p, SIMAVR_BYTE_CYCLES / F_CPU) for p in FRAME_BYTES}
    print('\ncommand -> bus latency [ms] (one frame on the wire: ' + ', '.join(
        f'{p} {w["nominal_frame_ms"]:.2f} nominal / {w["simavr_frame_ms"]:.2f} simavr'
        for p, w in wire.items()) + ')')
    print(f'{"protocol":8} {"tick":>15} {"n":>4} {"miss":>4} {"median":>7} {"p90":>7} '
          f'{"min":>6} {"max":>7}  path')
    for r in lats:
        if 'median_ms' not in r:
            print(f'{r["protocol"]:8} {str(r["kernel_tick_hz"]):>15} {r["commands"]:4d} '
                  f'{r["missed"]:4d}   (no command reached the bus)  {r["path"]}')
            continue
        print(f'{r["protocol"]:8} {str(r["kernel_tick_hz"]):>15} {r["commands"]:4d} '
              f'{r["missed"]:4d} {r["median_ms"]:7.2f} {r["p90_ms"]:7.2f} {r["min_ms"]:6.2f} '
              f'{r["max_ms"]:7.2f}  {r["path"]}')
    out = {'bench': 'bridge', 'host': platform.node(), 'python': platform.python_version(),
           'duration_s': args.duration_s, 'baud': BAUD,
           'targets': {'rate_pct_of_link_limit': 90.0, 'median_latency_ms': 5.0},
           'rate': rates, 'latency': lats,
           'harness_pc': state.pc, 'harness_bus': state.bus}
    path = pathlib.Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2, default=str) + '\n')
    print(f'\nwrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
