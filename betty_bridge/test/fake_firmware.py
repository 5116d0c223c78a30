"""FakeFirmware: a test double of the CM-2+ on a pty, for bridge tests that run without simavr.

It speaks the protocol of firmware/PROTOCOL.md from the firmware's side: decodes SYNC_WRITE
and KERNEL frames, moves ten virtual servos straight to their goals and sends a
TORQUE_REPORT every `report_period_s` (and a STATUS every 8th). The real firmware is tested
against the bridge in tests/test_bridge_sil.py; this double only serves the node's own tests.
The pty is reached through a stable symlink so it can be closed and recreated like an
unplugged USB adapter.
"""
import os
import pathlib
import pty
import select
import threading
import time
import tty

from betty_bridge import protocol


class FakeFirmware:

    def __init__(self, link_path, positions=(512,) * 10, loads=(0,) * 10,
                 report_period_s=0.02):
        self.link_path = pathlib.Path(link_path)
        self.positions = list(positions)
        self.loads = list(loads)
        self.report_period_s = report_period_s
        self.decoder = protocol.StreamDecoder(protocol.TO_FIRMWARE)
        self.received = []              # (monotonic time, frame) of every decoded frame
        self.seq = 0
        self.extra = b''                # bytes to inject once before the next report
        self._master = None
        self._slave = None
        self._stop = threading.Event()
        self._thread = None
        self._lock = threading.Lock()

    def open(self):
        master, slave = pty.openpty()
        tty.setraw(master)
        tty.setraw(slave)
        if self.link_path.is_symlink() or self.link_path.exists():
            self.link_path.unlink()
        self.link_path.symlink_to(os.ttyname(slave))
        with self._lock:
            self._master, self._slave = master, slave

    def close(self):
        """Unplug: close both pty ends and remove the link, as a vanished device."""
        with self._lock:
            master, slave = self._master, self._slave
            self._master = self._slave = None
        for fd in (master, slave):
            if fd is not None:
                os.close(fd)
        if self.link_path.is_symlink():
            self.link_path.unlink()

    def start(self):
        self.open()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        if self._thread:
            self._thread.join(2.0)
        self.close()

    def sync_writes(self):
        return [(t, f) for t, f in self.received if isinstance(f, protocol.SyncWrite)]

    def _run(self):
        next_report = time.monotonic()
        while not self._stop.is_set():
            with self._lock:
                master = self._master
            if master is None:
                time.sleep(0.01)
                continue
            timeout = max(0.0, next_report - time.monotonic())
            try:
                ready, _, _ = select.select([master], [], [], timeout)
                if ready:
                    data = os.read(master, 4096)
                    now = time.monotonic()
                    for f in self.decoder.feed(data):
                        self.received.append((now, f))
                        if isinstance(f, protocol.SyncWrite):
                            self.positions = list(f.positions)
                if time.monotonic() >= next_report:
                    next_report += self.report_period_s
                    frame = self.extra + protocol.encode_torque_report(
                        self.seq, self.positions, self.loads, 1500, 100)
                    self.extra = b''
                    if self.seq % 8 == 7:
                        frame += protocol.encode_status(applied=len(self.sync_writes()))
                    self.seq = (self.seq + 1) & 0x7F
                    os.write(master, frame)
            except OSError:
                time.sleep(0.01)          # closed under us: wait for open()
