"""The serial link to the CM-2+ in background threads: open, read, write, reconnect.

No rclpy. `SerialLink` owns the port; nothing it does blocks the caller:

* an I/O thread opens the port (a device path, a pty path or any pyserial URL through
  `serial.serial_for_url`), reads whatever arrives, feeds the `StreamDecoder` and hands the
  decoded frames with their arrival time to `on_frames`; on an error or a vanished port it
  closes, reports the state through `on_state` and reopens with exponential backoff;
* `send()` writes a frame at once, from the caller's thread, when the line has room for
  it (nothing queued, the pacing below allows it): a command does not wait for a thread
  hand-off (with the GIL, waking the writer thread could cost milliseconds). Otherwise a
  writer thread sends it when the line has room. SYNC_WRITE goes through a one-frame
  "latest" slot: a newer frame supersedes one not yet written (a stale goal is worth
  nothing), and the count of superseded frames says the link was asked for more than it
  carries. Other frames (KERNEL) queue in order. Writes are paced to the line rate
  (bytes x bits_per_byte / baud), at most one frame ahead of the line, so no backlog builds
  in OS buffers, where it would only add latency. pyserial's POSIX `write()` hands the
  bytes to the kernel at once (no user-space buffer, so nothing to flush; `flush()` would
  be tcdrain, waiting for the line).
"""
from __future__ import annotations

import collections
import threading
import time
from typing import Callable
from typing import Optional

import serial

from betty_bridge import protocol

STATES = ('stopped', 'connecting', 'connected', 'disconnected')


class SerialLink:
    """A self-healing serial port; `send()` never blocks, callbacks run on the I/O thread."""

    def __init__(self, port: str, baud: int = 57600, *,
                 on_frames: Optional[Callable] = None,
                 on_state: Optional[Callable] = None,
                 accept=protocol.TO_PC,
                 backoff_initial_s: float = 0.1,
                 backoff_max_s: float = 5.0,
                 bits_per_byte: float = 10.0,
                 read_timeout_s: float = 0.05,
                 write_timeout_s: float = 0.5):
        if baud <= 0:
            raise ValueError(f'baud must be > 0, got {baud}')
        if not (0 < backoff_initial_s <= backoff_max_s):
            raise ValueError(f'need 0 < backoff_initial_s <= backoff_max_s, got '
                             f'{backoff_initial_s}, {backoff_max_s}')
        self.port = port
        self.baud = int(baud)
        self.bits_per_byte = float(bits_per_byte)
        self._on_frames = on_frames or (lambda frames, t: None)
        self._on_state = on_state or (lambda state, detail: None)
        self.decoder = protocol.StreamDecoder(accept)
        self._backoff_initial_s = backoff_initial_s
        self._backoff_max_s = backoff_max_s
        self._read_timeout_s = read_timeout_s
        self._write_timeout_s = write_timeout_s

        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        # one write() at a time, and the pacing state: when the line will have sent
        # everything written so far, and how far ahead of it we write (one frame)
        self._write_lock = threading.Lock()
        self._line_free_s = 0.0
        self._ahead_s = 0.0
        self._stop = threading.Event()
        self._ser = None
        self._broken = False
        self._latest: Optional[bytes] = None
        self._fifo = collections.deque(maxlen=16)
        self._threads = []

        self.state = 'stopped'
        self.last_error = ''
        self.connects = 0
        self.open_failures = 0
        self.frames_written = 0
        self.bytes_written = 0
        self.bytes_read = 0
        self.superseded = 0
        self.write_errors = 0
        self.write_timeouts = 0
        self.last_write_s = float('nan')   # monotonic time the last frame left write()
        self.direct_writes = 0             # frames written by send() itself

    # -- public ---------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self.state == 'connected'

    def byte_time_s(self) -> float:
        return self.bits_per_byte / self.baud

    def start(self) -> None:
        if self._threads:
            return
        self._stop.clear()
        self._set_state('connecting', self.port)
        for target, name in ((self._io_loop, 'betty-link-io'),
                             (self._write_loop, 'betty-link-write')):
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        with self._lock:
            ser = self._ser
            self._wake.notify_all()
        if ser is not None:
            _cancel(ser)
        for th in self._threads:
            th.join(timeout_s)
        self._threads = []
        self._close()
        self.state = 'stopped'

    def send(self, frame: bytes, replace: bool = True) -> bool:
        """Send or queue a frame; False (nothing sent or queued) when not connected.

        Written at once from the caller's thread when nothing waits before it and the line
        has room (the pacing allows it; the write is a kernel copy of a few bytes, it does
        not wait for the line). Otherwise queued: replace=True, the frame takes the one
        "latest" slot (SYNC_WRITE); replace=False, it is queued in order after any other
        such frame (KERNEL).
        """
        frame = bytes(frame)
        with self._lock:
            if self.state != 'connected':
                return False
            ser = self._ser
            direct = (ser is not None and self._latest is None and not self._fifo
                      and self._write_lock.acquire(blocking=False))
            if not direct:
                self._queue(frame, replace)
                return True
        try:
            if self._line_free_s - self._ahead_s > time.monotonic():
                with self._lock:                 # the line is busy: the writer paces it
                    self._queue(frame, replace)
                return True
            self.direct_writes += 1
            self._write(ser, frame)
        finally:
            self._write_lock.release()
        return True

    def _queue(self, frame: bytes, replace: bool) -> None:
        """Hand a frame to the writer thread (self._lock held)."""
        if replace:
            if self._latest is not None:
                self.superseded += 1
            self._latest = frame
        else:
            self._fifo.append(frame)
        self._wake.notify_all()

    # -- threads --------------------------------------------------------------------------
    def _set_state(self, state: str, detail: str = '') -> None:
        self.state = state
        try:
            self._on_state(state, detail)
        except Exception as exc:  # noqa: BLE001 - a callback bug must not kill the link
            self.last_error = f'on_state callback failed: {exc!r}'

    def _open(self):
        ser = serial.serial_for_url(self.port, do_not_open=True)
        ser.baudrate = self.baud
        ser.bytesize = serial.EIGHTBITS
        ser.parity = serial.PARITY_NONE
        ser.stopbits = serial.STOPBITS_ONE
        ser.timeout = self._read_timeout_s
        ser.write_timeout = self._write_timeout_s
        ser.open()
        try:
            ser.reset_input_buffer()
        except (serial.SerialException, OSError):
            pass
        return ser

    def _close(self) -> None:
        with self._lock:
            ser, self._ser = self._ser, None
            self._latest = None
            self._fifo.clear()
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass

    def _io_loop(self) -> None:
        backoff = self._backoff_initial_s
        while not self._stop.is_set():
            try:
                ser = self._open()
            except (serial.SerialException, OSError, ValueError) as exc:
                self.open_failures += 1
                self.last_error = f'cannot open {self.port}: {exc}'
                if self.state != 'disconnected':
                    self._set_state('disconnected', self.last_error)
                self._stop.wait(backoff)
                backoff = min(2.0 * backoff, self._backoff_max_s)
                continue
            backoff = self._backoff_initial_s
            self.decoder.reset()
            with self._lock:
                self._ser = ser
                self._broken = False
            self.connects += 1
            self._set_state('connected', self.port)
            detail = self._read_until_error(ser)
            self._close()
            if self._stop.is_set():
                break
            self.last_error = detail
            self._set_state('disconnected', detail)
            self._stop.wait(backoff)

    def _read_until_error(self, ser) -> str:
        while not self._stop.is_set():
            try:
                data = ser.read(ser.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                return f'{self.port}: read failed: {exc}'
            t = time.monotonic()
            if self._broken:
                return f'{self.port}: write failed: {self.last_error}'
            if not data:
                continue
            self.bytes_read += len(data)
            frames = self.decoder.feed(data)
            if frames:
                try:
                    self._on_frames(frames, t)
                except Exception as exc:  # noqa: BLE001 - a callback bug must not kill I/O
                    self.last_error = f'on_frames callback failed: {exc!r}'
        return 'stopped'

    def _write_loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                while (not self._stop.is_set()
                       and (self._ser is None or (self._latest is None and not self._fifo))):
                    self._wake.wait(0.5)
                if self._stop.is_set():
                    return
            # Pace to the line, one frame ahead: the next frame is written while the last is
            # still going out, so wake-up jitter never leaves the line idle, and no more than
            # one frame ever waits in OS buffers. A newer frame may arrive meanwhile.
            wait_s = self._line_free_s - self._ahead_s - time.monotonic()
            if wait_s > 0:
                self._stop.wait(wait_s)
                continue                         # look again: send() may have written
            with self._write_lock:
                with self._lock:
                    ser = self._ser
                    if self._fifo:
                        frame = self._fifo.popleft()
                    else:
                        frame, self._latest = self._latest, None
                if ser is not None and frame is not None:
                    self._write(ser, frame)

    def _write(self, ser, frame: bytes) -> None:
        """write() one frame and advance the pacing (self._write_lock held)."""
        try:
            ser.write(frame)
        except serial.SerialTimeoutException:
            self.write_timeouts += 1
            return
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            self.write_errors += 1
            self.last_error = f'{exc}'
            self._broken = True
            _cancel(ser)
            return
        now = time.monotonic()
        self.last_write_s = now
        self.frames_written += 1
        self.bytes_written += len(frame)
        self._ahead_s = len(frame) * self.byte_time_s()
        self._line_free_s = max(now, self._line_free_s) + self._ahead_s


def _cancel(ser) -> None:
    """Wake a blocked read (pyserial's POSIX ports support it; URL handlers may not)."""
    try:
        ser.cancel_read()
    except (AttributeError, NotImplementedError, serial.SerialException, OSError):
        pass
