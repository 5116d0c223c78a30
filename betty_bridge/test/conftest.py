"""Fixtures of the betty_bridge tests (the real packages are imported by the root conftest)."""
import importlib.util
import pathlib

import pytest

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
