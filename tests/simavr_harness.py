"""Run the CM-2+ firmware on the simavr harness (firmware/sim) from Python.

The harness `build/firmware-host/sim/betty_simavr` runs an AVR .elf on a simulated
ATmega128 at 16 MHz, bridges USART1 (the PC link) to a pty and puts ten virtual Dynamixel
servos on USART0. This module starts it, reads the pty path it prints, talks to its
command channel and stops it cleanly. Tests, the bridge and the twin reuse it:

    import sys, pathlib
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[N] / 'tests'))
    import simavr_harness

    reason = simavr_harness.missing()            # None when harness and .elf are built
    with simavr_harness.SimavrHarness(bus_log=tmp_path / 'bus.log') as sim:
        with sim.serial() as port:               # pyserial, 57600 8N1, like /dev/ttyUSB0
            port.write(frame)
            ...
        state = sim.state()                      # goal/position/load of every servo
        state.servos[5]['goal']
    # leaving the block stops the harness (quit, then SIGTERM, then SIGKILL)

`sim.port` is the pty path for any other program (e.g. `bridge_node --port <path>`).
Log readers `read_bus_log`, `read_pc_log`, `read_switch_log` parse the harness's logs
(formats in firmware/sim/README.md). Paths can be overridden with the environment
variables BETTY_SIMAVR (harness binary) and BETTY_FIRMWARE_ELF (firmware).
"""
from __future__ import annotations

import dataclasses
import os
import pathlib
import queue
import signal
import subprocess
import tempfile
import threading
import time
from typing import Optional

REPO = pathlib.Path(__file__).resolve().parents[1]
HARNESS = pathlib.Path(os.environ.get(
    'BETTY_SIMAVR', REPO / 'build' / 'firmware-host' / 'sim' / 'betty_simavr'))
FIRMWARE_ELF = pathlib.Path(os.environ.get(
    'BETTY_FIRMWARE_ELF', REPO / 'build' / 'firmware-avr' / 'betty_firmware.elf'))
SELFTEST_ECHO_ELF = HARNESS.parent / 'test' / 'sim_echo.elf'
SELFTEST_RELAY_ELF = HARNESS.parent / 'test' / 'sim_relay.elf'
F_CPU_HZ = 16_000_000
PC_BAUD = 57600


class HarnessError(RuntimeError):
    """The harness did not start, answer or stop as expected; the message says how."""


def missing(elf=None) -> Optional[str]:
    """Why the harness cannot run `elf` (default: the firmware), or None if it can."""
    elf = pathlib.Path(elf) if elf is not None else FIRMWARE_ELF
    if not HARNESS.is_file():
        return f'simavr harness not built: {HARNESS} (run `make firmware`)'
    if not elf.is_file():
        return f'AVR program not built: {elf} (run `make firmware`)'
    return None


def skip_unless_runnable(elf=None) -> None:
    """In a test: skip when the harness cannot run `elf` here, with the reason; when the
    environment sets CI, fail instead (a CI run must not pass by skipping its SIL suites)."""
    import os

    import pytest
    reason = missing(elf)
    if reason is None:
        return
    if os.environ.get('CI'):
        pytest.fail(f'CI is set and the SIL suite cannot run: {reason}')
    pytest.skip(reason)


def sil_mark(elf=None):
    """A module's `pytestmark`: skip when the harness cannot run, unless CI is set (then the
    tests run and fail on the missing harness)."""
    import os

    import pytest
    reason = missing(elf)
    return pytest.mark.skipif(reason is not None and not os.environ.get('CI'),
                              reason=reason or '')


@dataclasses.dataclass
class HarnessState:
    """One STATE block: `servos[id]` maps field -> value (ints, except joint/model)."""
    cycle: int
    time_s: float
    servos: dict
    bus: dict
    pc: dict


def _fields(words) -> dict:
    out = {}
    for w in words:
        key, _, value = w.partition('=')
        try:
            out[key] = int(value)
        except ValueError:
            try:
                out[key] = float(value)
            except ValueError:
                out[key] = value
    return out


def parse_state(lines) -> HarnessState:
    """The lines of one STATE ... STATE end block -> HarnessState."""
    head = _fields(lines[0].split()[1:])
    servos, bus, pc = {}, {}, {}
    for line in lines[1:]:
        kind, *words = line.split()
        if kind == 'SERVO':
            f = _fields(words)
            servos[f['id']] = f
        elif kind == 'BUS':
            bus = _fields(words)
        elif kind == 'PC':
            pc = _fields(words)
    return HarnessState(head['cycle'], head['time_s'], servos, bus, pc)


class SimavrHarness:
    """One running harness process. Use as a context manager, or start() / stop().

    elf            firmware to run (default FIRMWARE_ELF)
    realtime       pace simulated time to the wall clock (default); False = as fast as
                   the host can (timings stay exact in simulated cycles either way)
    time_limit_s   stop after this much simulated time (None = never)
    bus_log, pc_log, switch_log   log files (formats: firmware/sim/README.md)
    switch_vector  interrupt vector to trace (e.g. 12 = TIMER1_COMPA) into switch_log
    args           further harness options, e.g. ('--servo-silent', '3')
    """

    def __init__(self, elf=None, *, realtime=True, time_limit_s=None, bus_log=None,
                 pc_log=None, switch_log=None, switch_vector=None, args=(),
                 start_timeout_s=10.0):
        self.elf = pathlib.Path(elf) if elf is not None else FIRMWARE_ELF
        self.argv = [str(HARNESS), '--exit-on-stdin-eof']
        if not realtime:
            self.argv.append('--fast')
        if time_limit_s is not None:
            self.argv += ['--time-limit', repr(float(time_limit_s))]
        for opt, value in (('--bus-log', bus_log), ('--pc-log', pc_log),
                           ('--switch-log', switch_log), ('--switch-vector', switch_vector)):
            if value is not None:
                self.argv += [opt, str(value)]
        self.argv += [str(a) for a in args]
        self.argv.append(str(self.elf))
        self.start_timeout_s = start_timeout_s
        self.port: Optional[str] = None
        self.returncode: Optional[int] = None
        self.final_state: Optional[HarnessState] = None
        self.exit_line: Optional[str] = None
        self._proc: Optional[subprocess.Popen] = None
        self._lines: queue.Queue = queue.Queue()
        self._stderr = tempfile.TemporaryFile(mode='w+')
        self._reader: Optional[threading.Thread] = None

    # -- life cycle ----------------------------------------------------------------------
    def start(self) -> 'SimavrHarness':
        reason = missing(self.elf)
        if reason:
            raise HarnessError(reason)
        self._proc = subprocess.Popen(self.argv, stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._stderr,
                                      text=True, bufsize=1)
        self._reader = threading.Thread(target=self._read_stdout, daemon=True)
        self._reader.start()
        line = self._next_line(self.start_timeout_s)
        if not line.startswith('PTY '):
            self.stop()
            raise HarnessError(f'harness printed {line!r} instead of "PTY <path>"; '
                               f'stderr: {self.stderr_text()[-500:]}')
        self.port = line.split(None, 1)[1]
        ready = self._next_line(self.start_timeout_s)
        if not ready.startswith('READY'):
            self.stop()
            raise HarnessError(f'harness printed {ready!r} instead of READY')
        return self

    def stop(self, timeout_s=5.0) -> Optional[int]:
        """Ask the harness to quit, escalate to SIGTERM then SIGKILL; returns its exit code.

        The final STATE block it prints on the way out is kept in `final_state`.
        """
        proc = self._proc
        if proc is None:
            return self.returncode
        if proc.poll() is None:
            try:
                proc.stdin.write('quit\n')
                proc.stdin.flush()
            except (BrokenPipeError, ValueError, OSError):
                pass
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout_s)
        if self._reader is not None:
            self._reader.join(timeout_s)
        self._collect_exit()
        try:
            proc.stdin.close()
        except (BrokenPipeError, OSError):
            pass
        self.returncode = proc.returncode
        self._proc = None
        return self.returncode

    def wait(self, timeout_s: float) -> int:
        """Wait for the harness to end by itself (e.g. --time-limit); returns its code."""
        if self._proc is None:
            return self.returncode
        self._proc.wait(timeout_s)
        return self.stop()

    def __enter__(self) -> 'SimavrHarness':
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def stderr_text(self) -> str:
        self._stderr.flush()
        self._stderr.seek(0)
        return self._stderr.read()

    # -- talking to it -------------------------------------------------------------------
    def serial(self, timeout=0.5, **kwargs):
        """Open the pty with pyserial at 57600 8N1, as the bridge opens /dev/ttyUSB0."""
        import serial  # pyserial; imported here so log readers work without it
        return serial.Serial(self.port, PC_BAUD, timeout=timeout, **kwargs)

    def command(self, line: str, reply_prefix: str, timeout_s=5.0) -> str:
        """Send one stdin command; return the first stdout line starting with reply_prefix."""
        self._send(line)
        return self._wait_for(reply_prefix, timeout_s)

    def state(self, timeout_s=5.0) -> HarnessState:
        """Servo goals, positions and loads and the link counters, as of now."""
        self._send('state')
        lines = [self._wait_for('STATE ', timeout_s)]
        deadline = time.monotonic() + timeout_s
        while not lines[-1].startswith('STATE end'):
            lines.append(self._next_line(max(0.01, deadline - time.monotonic())))
        return parse_state(lines[:-1])

    def flush_logs(self, timeout_s=5.0) -> int:
        """Make the harness write out its log buffers; returns the cycle it did so at."""
        return int(self.command('flush', 'FLUSHED', timeout_s).split('=')[1])

    def cycle(self, timeout_s=5.0) -> int:
        return int(self.command('cycle', 'CYCLE', timeout_s).split()[1])

    def set_silent(self, servo_id: int, silent: bool = True) -> None:
        self.command(f'silent {int(servo_id)} {int(bool(silent))}', 'OK silent')

    def set_error(self, servo_id: int, bits: int) -> None:
        self.command(f'error {int(servo_id)} {int(bits)}', 'OK error')

    # -- internals -----------------------------------------------------------------------
    def _read_stdout(self) -> None:
        for line in self._proc.stdout:
            self._lines.put(line.rstrip('\n'))
        self._lines.put(None)

    def _next_line(self, timeout_s: float) -> str:
        try:
            line = self._lines.get(timeout=timeout_s)
        except queue.Empty:
            raise HarnessError(f'no output from the harness within {timeout_s:.1f} s') from None
        if line is None:
            self._lines.put(None)
            raise HarnessError(f'the harness ended (stderr: {self.stderr_text()[-500:]!r})')
        return line

    def _wait_for(self, prefix: str, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise HarnessError(f'no "{prefix}" line from the harness in {timeout_s} s')
            line = self._next_line(left)
            if line.startswith(prefix):
                return line
            if line.startswith('ERROR'):
                raise HarnessError(line)

    def _send(self, line: str) -> None:
        if not self.alive:
            raise HarnessError('the harness is not running')
        self._proc.stdin.write(line + '\n')
        self._proc.stdin.flush()

    def _collect_exit(self) -> None:
        block = None
        while True:
            try:
                line = self._lines.get_nowait()
            except queue.Empty:
                break
            if line is None:
                break
            if line.startswith('STATE ') and not line.startswith('STATE end'):
                block = [line]
            elif line.startswith('STATE end') and block:
                self.final_state = parse_state(block)
                block = None
            elif block is not None:
                block.append(line)
            elif line.startswith('EXIT'):
                self.exit_line = line


# -- log readers ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class BusPacket:
    """One line of the bus log."""
    start_cycle: int
    end_cycle: int
    direction: str       # 'fw>bus' (firmware to servos) or 'bus>fw' (a servo's status)
    data: bytes
    pins: str            # PE2 PE3 at the start, e.g. '10'
    note: str            # '', 'junk', 'partial', 'bad_checksum', 'lost=N'


def read_bus_log(path) -> list:
    out = []
    for line in pathlib.Path(path).read_text().splitlines():
        if not line or line.startswith('#'):
            continue
        start, end, direction, hexdata, pins, *note = line.split()
        out.append(BusPacket(int(start), int(end), direction, bytes.fromhex(hexdata),
                             pins.partition('=')[2], ' '.join(note)))
    return out


def read_pc_log(path) -> list:
    """[(cycle, direction, byte)], sorted by cycle; direction 'pc>fw' or 'fw>pc'."""
    out = []
    for line in pathlib.Path(path).read_text().splitlines():
        if not line or line.startswith('#'):
            continue
        cycle, direction, byte = line.split()
        out.append((int(cycle), direction, int(byte, 16)))
    out.sort(key=lambda r: r[0])
    return out


def read_switch_log(path) -> list:
    """[dict] of every traced ISR (entry, exit, cycles, sp_in, sp_out, switched, ...)."""
    out = []
    for line in pathlib.Path(path).read_text().splitlines():
        if line.startswith('SWITCH '):
            f = {}
            for w in line.split()[1:]:
                key, _, value = w.partition('=')
                f[key] = int(value, 0)
            out.append(f)
    return out


def cycles_to_us(cycles) -> float:
    return cycles * 1e6 / F_CPU_HZ
