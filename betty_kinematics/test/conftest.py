"""Fixtures of the betty_kinematics tests.

pytest's importlib mode names this folder's modules `betty_kinematics.test.*` and, finding no
`__init__.py` in the source folder `betty_kinematics/`, puts an empty namespace module
`betty_kinematics` in sys.modules that hides the installed package. Put the real one back.
"""
import importlib
import sys

_shadow = sys.modules.get('betty_kinematics')
if _shadow is not None and getattr(_shadow, '__file__', None) is None:
    del sys.modules['betty_kinematics']
    importlib.import_module('betty_kinematics')
