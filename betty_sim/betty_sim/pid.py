"""The firmware's PID (firmware/src/pid.c), loaded from the host build with ctypes. Pure.

    pid = Pid.load()                          # build/firmware-host/libbetty_pid.so
    tick_hz = pid.update(latency_us, jitter_us)

The library is the same C file the ATmega128 runs (firmware/README.md), so the twin and the
robot close the latency loop with one PID. `load()` refuses a library whose struct sizes
differ from the binding below (pid_config_size / pid_state_size), and raises
PidUnavailable, naming the path and the build command, when there is none.
"""
from __future__ import annotations

import ctypes
import os
import pathlib
from typing import Optional

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_LIBRARY = REPO_ROOT / 'build' / 'firmware-host' / 'libbetty_pid.so'
LIBRARY_ENV = 'BETTY_PID_LIBRARY'


class PidUnavailable(RuntimeError):
    """No usable libbetty_pid.so."""


class PidConfig(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int32) for name in (
        'setpoint_us', 'kp_q12', 'ki_q12', 'kd_q12', 'jitter_weight_q8', 'min_hz', 'max_hz',
        'error_clamp_us')]


class PidState(ctypes.Structure):
    _fields_ = [('cfg', PidConfig)] + [(name, ctypes.c_int32) for name in (
        'integral_q12', 'prev_error_us', 'output_hz', 'p_q12', 'd_q12', 'last_error_us',
        'updates')]


ERRORS = {-1: 'setpoint_us must be > 0', -2: 'gains and jitter_weight_q8 must be in 0..2047',
          -3: 'need 1 <= min_hz <= max_hz <= 16383', -4: 'error_clamp_us must be in 1..262143',
          -5: 'NULL pointer'}


def library_path() -> pathlib.Path:
    """$BETTY_PID_LIBRARY, else build/firmware-host/libbetty_pid.so of this checkout."""
    env = os.environ.get(LIBRARY_ENV)
    return pathlib.Path(env) if env else DEFAULT_LIBRARY


def _open(path: pathlib.Path):
    if not path.exists():
        raise PidUnavailable(f'{path}: no firmware PID library; build it with '
                             '`make firmware-host` (or set $BETTY_PID_LIBRARY)')
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise PidUnavailable(f'{path}: cannot load: {exc}') from exc
    lib.pid_default_config.argtypes = [ctypes.POINTER(PidConfig)]
    lib.pid_default_config.restype = None
    lib.pid_check_config.argtypes = [ctypes.POINTER(PidConfig)]
    lib.pid_check_config.restype = ctypes.c_int
    lib.pid_init.argtypes = [ctypes.POINTER(PidState), ctypes.POINTER(PidConfig),
                             ctypes.c_int32]
    lib.pid_init.restype = ctypes.c_int
    lib.pid_update.argtypes = [ctypes.POINTER(PidState), ctypes.c_uint32, ctypes.c_uint32]
    lib.pid_update.restype = ctypes.c_int32
    lib.pid_config_size.restype = ctypes.c_size_t
    lib.pid_state_size.restype = ctypes.c_size_t
    for name, cls, size in (('config', PidConfig, lib.pid_config_size()),
                            ('state', PidState, lib.pid_state_size())):
        if ctypes.sizeof(cls) != size:
            raise PidUnavailable(f'{path}: pid_{name}_size() = {size} bytes, the binding '
                                 f'expects {ctypes.sizeof(cls)}: rebuild or update pid.py')
    return lib


class Pid:
    """One PID state driven through the C library."""

    def __init__(self, lib, path: pathlib.Path, config: Optional[PidConfig] = None,
                 start_hz: int = 10):
        self._lib = lib
        self.path = path
        if config is None:
            config = PidConfig()
            lib.pid_default_config(ctypes.byref(config))
        rc = lib.pid_check_config(ctypes.byref(config))
        if rc != 0:
            raise ValueError(f'PID config rejected by pid_check_config: '
                             f'{ERRORS.get(rc, rc)} ({self.describe(config)})')
        self.config = config
        self.state = PidState()
        self.reset(start_hz)

    @classmethod
    def load(cls, path=None, config: Optional[PidConfig] = None, start_hz: int = 10) -> 'Pid':
        path = pathlib.Path(path) if path is not None else library_path()
        return cls(_open(path), path, config, start_hz)

    @staticmethod
    def describe(cfg: PidConfig) -> str:
        return ', '.join(f'{n}={getattr(cfg, n)}' for n, _ in PidConfig._fields_)

    def reset(self, start_hz: int = 10) -> None:
        rc = self._lib.pid_init(ctypes.byref(self.state), ctypes.byref(self.config),
                                int(start_hz))
        if rc != 0:
            raise ValueError(f'pid_init failed: {ERRORS.get(rc, rc)}')

    def update(self, latency_us: int, jitter_us: int) -> int:
        """One step on a finished torque round -> the new tick rate [Hz]."""
        lat = min(max(int(latency_us), 0), 0xFFFFFFFF)
        jit = min(max(int(jitter_us), 0), 0xFFFFFFFF)
        return int(self._lib.pid_update(ctypes.byref(self.state), lat, jit))

    @property
    def output_hz(self) -> int:
        return int(self.state.output_hz)

    @property
    def setpoint_us(self) -> int:
        return int(self.config.setpoint_us)
