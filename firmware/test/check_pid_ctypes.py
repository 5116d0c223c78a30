"""ctest: libbetty_pid.so seen through the twin's ctypes binding (betty_sim/betty_sim/pid.py,
the one binding of it) agrees with the C structs and behaves.

Usage: check_pid_ctypes.py <path to libbetty_pid.so>
"""
import importlib.util
import pathlib
import sys

BINDING = pathlib.Path(__file__).resolve().parents[2] / 'betty_sim' / 'betty_sim' / 'pid.py'


def _binding():
    """betty_sim/pid.py by path (it needs nothing but the standard library)."""
    spec = importlib.util.spec_from_file_location('betty_pid_binding', BINDING)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv) -> int:
    pid_mod = _binding()
    pid = pid_mod.Pid.load(argv[1], start_hz=10)   # raises if the struct sizes disagree
    cfg = pid.config
    assert cfg.min_hz >= 1 and cfg.max_hz >= cfg.min_hz, pid.describe(cfg)
    assert pid.output_hz == 10, pid.output_hz
    # a round far slower than the set point asks for a faster tick
    hz = pid.update(latency_us=10 * cfg.setpoint_us, jitter_us=0)
    assert cfg.min_hz <= hz <= cfg.max_hz and hz > 10, hz
    # closed loop on latency = 7 ms + 10 periods: settles near 769 Hz at the 20 ms default
    for _ in range(200):
        hz = pid.update(latency_us=7000 + 10 * 1_000_000 // hz, jitter_us=0)
    assert abs(7000 + 10 * 1_000_000 // hz - cfg.setpoint_us) < cfg.setpoint_us // 20, hz
    bad = pid_mod.PidConfig.from_buffer_copy(cfg)
    bad.min_hz = 0
    try:
        pid_mod.Pid.load(argv[1], config=bad)
    except ValueError as exc:
        assert 'min_hz' in str(exc), exc
    else:
        raise AssertionError('pid_check_config accepted min_hz = 0')
    print(f'pid_ctypes: ok ({argv[1]}, settled at {hz} Hz)')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
