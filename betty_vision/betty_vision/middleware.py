"""Middleware settings for large images (pure: environment only, no rclpy).

Fast DDS, the RMW here, moves samples between processes of one host through a shared-memory
segment of 512 KiB by default; a best-effort (SensorData QoS) image larger than that (a
640x480 bgr8 frame is 900 KiB) falls back to fragmented UDP and is mostly lost. The
profile config/fastdds_large_images.xml raises the segment to 16 MiB. It matters on the
publishing side: every process that publishes camera-size images must start with it.

    middleware.configure_large_images()   # before rclpy.init(); keeps a profile already set
"""
from __future__ import annotations

import os
import pathlib

PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
PROFILE_NAME = 'fastdds_large_images.xml'


def profile_path() -> pathlib.Path:
    """The bundled Fast DDS profile (source tree, else the colcon-installed share)."""
    here = pathlib.Path(__file__).resolve().parent.parent / 'config' / PROFILE_NAME
    if here.is_file():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return pathlib.Path(get_package_share_directory('betty_vision'), 'config',
                            PROFILE_NAME)
    except (ImportError, LookupError):
        return here


def configure_large_images(env=None) -> str | None:
    """Point Fast DDS at the large-image profile unless a profile is already configured or
    another RMW is selected. -> the profile path in force (None if not Fast DDS)."""
    env = os.environ if env is None else env
    rmw = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if not rmw.startswith('rmw_fastrtps'):
        return None
    if not env.get(PROFILE_ENV):
        path = profile_path()
        if not path.is_file():
            return None
        env[PROFILE_ENV] = str(path)
    return env[PROFILE_ENV]
