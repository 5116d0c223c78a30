"""Fixtures of the betty_kinematics node tests: rclpy's default context."""
import pytest

from betty_ros import testing


@pytest.fixture(scope='module')
def ros():
    yield from testing.default_context()
