"""Fixtures of the betty_ros tests: a private rclpy context."""
import pytest

from betty_ros import testing


@pytest.fixture(scope='session')
def ros_context():
    yield from testing.ros_context()
