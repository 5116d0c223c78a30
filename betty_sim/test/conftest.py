"""Fixtures of the betty_sim tests.

pytest's importlib mode names this folder's modules `betty_sim.test.*` and, finding no
`__init__.py` in the source folder `betty_sim/`, puts an empty namespace module `betty_sim`
in sys.modules that hides the installed package. Put the real one back.
"""
import importlib
import sys

for _name in ('betty_sim', 'betty_description'):
    _shadow = sys.modules.get(_name)
    if _shadow is not None and getattr(_shadow, '__file__', None) is None:
        del sys.modules[_name]
        importlib.import_module(_name)
