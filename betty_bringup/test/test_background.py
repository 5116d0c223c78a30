"""background: every thread of the process gets the higher nice value, none a lower one."""
import os
import subprocess
import sys

CHILD = '''
import os, threading, time
from betty_bringup import background
stop = threading.Event()
workers = [threading.Thread(target=stop.wait) for _ in range(3)]
for w in workers:
    w.start()
before = {int(t): os.getpriority(os.PRIO_PROCESS, int(t)) for t in os.listdir('/proc/self/task')}
changed = background.lower_priority(5)
after = {int(t): os.getpriority(os.PRIO_PROCESS, int(t)) for t in os.listdir('/proc/self/task')}
again = background.lower_priority(0)
stop.set()
print(len(before), changed, again, sorted(set(after[t] - before[t] for t in before)))
'''


def test_every_thread_is_lowered_by_the_given_nice_and_zero_changes_nothing():
    out = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True,
                         timeout=60, check=True).stdout.split(maxsplit=3)
    threads, changed, again, deltas = int(out[0]), int(out[1]), int(out[2]), out[3].strip()
    start = os.getpriority(os.PRIO_PROCESS, 0)
    assert threads >= 4 and changed == (threads if start < 19 else 0) and again == 0
    assert deltas == f'[{min(5, 19 - start)}]'
