"""The stream gate of the paper (§4.5): a face in N consecutive checks, taken at least
`interval_s` apart, triggers one drawing.

Frames that arrive before the next check is due are not examined at all (`due()` is
False), so a 30 Hz camera costs one detection a second. A check without a face resets the
streak. After a trigger the gate is disarmed: it re-arms only once a check has found no
face (the sitter left) or on `reset()`, so one sitter gives one drawing and not one every
N seconds. Pure logic, no clock of its own: the caller passes the time.
"""
from __future__ import annotations


class StreamGate:
    """consecutive: checks in a row that must find a face (>= 1);
    interval_s: least time between two checks [s] (>= 0)."""

    def __init__(self, consecutive: int = 3, interval_s: float = 1.0):
        if isinstance(consecutive, bool) or not isinstance(consecutive, int) or consecutive < 1:
            raise ValueError(f'consecutive must be an integer >= 1, got {consecutive!r}')
        if not interval_s >= 0:
            raise ValueError(f'interval_s must be >= 0, got {interval_s!r}')
        self.consecutive = consecutive
        self.interval_s = float(interval_s)
        self.reset()

    def reset(self) -> None:
        """Forget the streak and re-arm."""
        self.streak = 0
        self.armed = True
        self._last_check_s = None

    def due(self, now_s: float) -> bool:
        """True if a check may be taken at `now_s` (first check, or interval_s elapsed)."""
        return self._last_check_s is None or now_s - self._last_check_s >= self.interval_s

    def update(self, now_s: float, face_found: bool) -> bool:
        """Record the result of a check taken at `now_s`; True when it triggers a drawing.

        Raises ValueError if the check was not due (call `due()` first).
        """
        if not self.due(now_s):
            raise ValueError(f'check at t={now_s!r} s is not due: the last was at '
                             f't={self._last_check_s!r} s, interval {self.interval_s} s')
        self._last_check_s = now_s
        if not face_found:
            self.streak = 0
            self.armed = True
            return False
        self.streak += 1
        if self.armed and self.streak >= self.consecutive:
            self.armed = False
            return True
        return False
