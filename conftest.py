"""Test-session settings for every test folder of the repository."""
import os
import random

# Each test session talks DDS on its own domain, on this host only, so concurrent sessions
# (and anything else running here) never see each other's nodes.
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('MUJOCO_GL', 'egl')

# pytest's importlib mode names `<pkg>/test/test_x.py` as module `<pkg>.test.test_x` and would
# create an empty namespace module `<pkg>` for the source folder (it has no __init__.py),
# hiding the installed package. Importing the real packages first makes pytest use them.
import importlib  # noqa: E402

for _package in ('betty_description', 'betty_ros', 'betty_kinematics', 'betty_vision',
                 'betty_bridge', 'betty_sim', 'betty_bringup'):
    importlib.import_module(_package)
