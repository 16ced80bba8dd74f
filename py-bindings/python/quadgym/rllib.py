"""Deprecated alias of :mod:`quadgym.train.rllib`, kept for one release (removed in quadgym 0.3).

Importing it warns once (a ``DeprecationWarning`` that names the new path) and then *is* the new module, so
every name, private ones included, keeps working.
"""

from __future__ import annotations

import importlib
import sys
import warnings

warnings.warn(
    "quadgym.rllib moved to quadgym.train.rllib; the old path will be removed in quadgym 0.3",
    DeprecationWarning,
    stacklevel=2,
)
sys.modules[__name__] = importlib.import_module("quadgym.train.rllib")
