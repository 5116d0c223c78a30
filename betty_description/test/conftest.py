"""Fixtures of the betty_description tests.

pytest's importlib mode names this folder's modules `betty_description.test.*` and, finding no
`__init__.py` in the source folder `betty_description/`, puts an empty namespace module
`betty_description` in sys.modules that hides the installed package. Put the real one back.
"""
import importlib
import sys

_shadow = sys.modules.get('betty_description')
if _shadow is not None and getattr(_shadow, '__file__', None) is None:
    del sys.modules['betty_description']
    importlib.import_module('betty_description')
