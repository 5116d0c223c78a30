"""The observers (recorder_node, live_view_node) run behind the graph they watch.

On the 2-core machines the twin runs on, every CPU second an observer takes is one the twin
(real_time_factor 0: as fast as it can) does not get. An observer needs little CPU and never
needs it at once: its messages wait in the middleware's queue. So it lowers the CPU priority
(raises the nice value) of every thread of its process, the middleware's receive threads
included: it still gets its share when the machine is busy, after the graph's nodes.
"""
from __future__ import annotations

import os


def lower_priority(nice: int) -> int:
    """Raise the nice value of every thread of this process by `nice` (0: leave it; a value
    already higher stays) -> the number of threads changed. Linux only (/proc/self/task)."""
    if nice <= 0:
        return 0
    changed = 0
    for task in os.listdir('/proc/self/task'):
        tid = int(task)
        try:
            current = os.getpriority(os.PRIO_PROCESS, tid)
            target = min(19, current + nice)
            if target > current:
                os.setpriority(os.PRIO_PROCESS, tid, target)
                changed += 1
        except OSError:                      # the thread ended meanwhile
            continue
    return changed
