"""ctest: libbetty_pid.so seen through ctypes agrees with the C structs and behaves.

Usage: check_pid_ctypes.py <path to libbetty_pid.so>
"""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / 'tools'))

import pid_ctypes  # noqa: E402


def main(argv) -> int:
    lib = pid_ctypes.load(argv[1])          # raises if the struct sizes disagree
    cfg = lib.default_config()
    assert cfg.min_hz >= 1 and cfg.max_hz >= cfg.min_hz, pid_ctypes.config_dict(cfg)
    pid = lib.new(cfg, start_hz=10)
    assert pid.output_hz == 10, pid.output_hz
    # a round far slower than the set point asks for a faster tick
    hz = lib.update(pid, latency_us=10 * cfg.setpoint_us, jitter_us=0)
    assert cfg.min_hz <= hz <= cfg.max_hz and hz > 10, hz
    # closed loop on latency = 7 ms + 10 periods: settles near 769 Hz at the 20 ms default
    for _ in range(200):
        hz = lib.update(pid, latency_us=7000 + 10 * 1_000_000 // hz, jitter_us=0)
    assert abs(7000 + 10 * 1_000_000 // hz - cfg.setpoint_us) < cfg.setpoint_us // 20, hz
    bad = lib.default_config()
    bad.min_hz = 0
    try:
        lib.new(bad, start_hz=10)
    except ValueError as exc:
        assert 'min_hz' in str(exc), exc
    else:
        raise AssertionError('pid_init accepted min_hz = 0')
    print(f'pid_ctypes: ok ({argv[1]}, settled at {hz} Hz)')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
