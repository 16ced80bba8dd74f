"""Deprecated alias of :mod:`quadgym.train.compare`, kept for one release (removed in quadgym 0.3).

Importing it warns once (a ``DeprecationWarning`` that names the new path) and then *is* the new module, so
every name, private ones included, keeps working. ``python -m quadgym.compare`` runs the command with the same warning.
"""

from __future__ import annotations

import importlib
import sys
import warnings

warnings.warn(
    "quadgym.compare moved to quadgym.train.compare; the old path will be removed in quadgym 0.3",
    DeprecationWarning,
    stacklevel=2,
)
if __name__ == "__main__":
    from quadgym.train.compare import main

    sys.exit(main())
sys.modules[__name__] = importlib.import_module("quadgym.train.compare")
