"""What every bench script does the same way: run on one core and say how loaded the
machine was (the two cores here are shared, so every time is read as a ratio)."""
import os


def pin_one_core(last: bool = False):
    """Pin this process (and the threads it starts) to one CPU -> its number, or None."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
        cpu = cpus[-1] if last else cpus[0]
        os.sched_setaffinity(0, {cpu})
        return cpu
    except (AttributeError, OSError):
        return None


def print_load(when: str = 'at start') -> tuple:
    """Print the 1/5/15-minute load average -> it."""
    load = os.getloadavg()
    print(f'load average (1, 5, 15 min) {when}: %.2f %.2f %.2f' % load)
    return load
