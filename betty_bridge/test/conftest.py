"""Fixtures of the betty_bridge tests.

pytest's importlib mode names this folder's modules `betty_bridge.test.*` and, finding no
`__init__.py` in the source folder `betty_bridge/`, puts an empty namespace module
`betty_bridge` in sys.modules that hides the installed package. Put the real one back.
"""
import importlib
import importlib.util
import pathlib
import sys

import pytest

_shadow = sys.modules.get('betty_bridge')
if _shadow is not None and getattr(_shadow, '__file__', None) is None:
    del sys.modules['betty_bridge']
    importlib.import_module('betty_bridge')

_spec = importlib.util.spec_from_file_location(
    'betty_bridge_fake_firmware', pathlib.Path(__file__).with_name('fake_firmware.py'))
fake_firmware_module = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fake_firmware_module)


@pytest.fixture
def fake_firmware(tmp_path):
    """A started FakeFirmware (test double of the CM-2+) on a pty at tmp_path/'cm2'."""
    fw = fake_firmware_module.FakeFirmware(tmp_path / 'cm2').start()
    yield fw
    fw.stop()
