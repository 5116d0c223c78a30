"""ctypes binding of the firmware PID (firmware/src/pid.h) in libbetty_pid.so.

    from pid_ctypes import PidConfig, load
    lib = load('build/firmware-host/libbetty_pid.so')
    cfg = lib.default_config()            # PidConfig, every field an int32
    pid = lib.new(cfg, start_hz=10)       # PidState, checked against pid_state_size()
    tick_hz = lib.update(pid, latency_us=25000, jitter_us=300)

The struct layouts mirror pid.h field by field; `load` refuses a library whose
pid_config_size() / pid_state_size() differ from these classes.
"""
from __future__ import annotations

import ctypes
import pathlib


class PidConfig(ctypes.Structure):
    _fields_ = [
        ('setpoint_us', ctypes.c_int32),
        ('kp_q12', ctypes.c_int32),
        ('ki_q12', ctypes.c_int32),
        ('kd_q12', ctypes.c_int32),
        ('jitter_weight_q8', ctypes.c_int32),
        ('min_hz', ctypes.c_int32),
        ('max_hz', ctypes.c_int32),
        ('error_clamp_us', ctypes.c_int32),
    ]


class PidState(ctypes.Structure):
    _fields_ = [
        ('cfg', PidConfig),
        ('integral_q12', ctypes.c_int32),
        ('prev_error_us', ctypes.c_int32),
        ('output_hz', ctypes.c_int32),
        ('p_q12', ctypes.c_int32),
        ('d_q12', ctypes.c_int32),
        ('last_error_us', ctypes.c_int32),
        ('updates', ctypes.c_int32),
    ]


PID_ERRORS = {
    -1: 'setpoint_us must be > 0',
    -2: 'gains and jitter_weight_q8 must be in 0..2047',
    -3: 'need 1 <= min_hz <= max_hz <= 16383',
    -4: 'error_clamp_us must be in 1..262143',
    -5: 'NULL pointer',
}


class PidLibrary:
    """The loaded library with typed entry points."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.lib = ctypes.CDLL(str(self.path))
        lib = self.lib
        lib.pid_default_config.argtypes = [ctypes.POINTER(PidConfig)]
        lib.pid_default_config.restype = None
        lib.pid_check_config.argtypes = [ctypes.POINTER(PidConfig)]
        lib.pid_check_config.restype = ctypes.c_int
        lib.pid_init.argtypes = [ctypes.POINTER(PidState), ctypes.POINTER(PidConfig),
                                 ctypes.c_int32]
        lib.pid_init.restype = ctypes.c_int
        lib.pid_update.argtypes = [ctypes.POINTER(PidState), ctypes.c_uint32,
                                   ctypes.c_uint32]
        lib.pid_update.restype = ctypes.c_int32
        lib.pid_config_size.restype = ctypes.c_size_t
        lib.pid_state_size.restype = ctypes.c_size_t
        for name, cls, size in (('config', PidConfig, lib.pid_config_size()),
                                ('state', PidState, lib.pid_state_size())):
            if ctypes.sizeof(cls) != size:
                raise RuntimeError(f'{self.path}: pid_{name}_size() = {size} bytes but the '
                                   f'binding expects {ctypes.sizeof(cls)}: rebuild the '
                                   'library or update pid_ctypes.py')

    def default_config(self) -> PidConfig:
        cfg = PidConfig()
        self.lib.pid_default_config(ctypes.byref(cfg))
        return cfg

    def new(self, cfg: PidConfig, start_hz: int) -> PidState:
        state = PidState()
        rc = self.lib.pid_init(ctypes.byref(state), ctypes.byref(cfg), int(start_hz))
        if rc != 0:
            raise ValueError(f'pid_init: {PID_ERRORS.get(rc, rc)} (config {config_dict(cfg)})')
        return state

    def update(self, state: PidState, latency_us: int, jitter_us: int) -> int:
        latency = min(max(int(latency_us), 0), 0xFFFFFFFF)
        jitter = min(max(int(jitter_us), 0), 0xFFFFFFFF)
        return int(self.lib.pid_update(ctypes.byref(state), latency, jitter))


def config_dict(cfg: PidConfig) -> dict:
    return {name: getattr(cfg, name) for name, _ in PidConfig._fields_}


def load(path) -> PidLibrary:
    return PidLibrary(path)
