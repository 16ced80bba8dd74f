"""The deprecated module paths of 0.1, kept for one release: :func:`alias` makes an old module the new one."""

from __future__ import annotations

import importlib
import sys
import warnings


def alias(old: str, new: str) -> None:
    """Warns once (a ``DeprecationWarning`` naming ``new``, pointing at the importer) and puts module ``new`` in
    ``sys.modules`` under ``old``, so that every name of the new module, private ones included, works."""
    warnings.warn(
        f"{old} moved to {new}; the old path will be removed in quadgym 0.3", DeprecationWarning, stacklevel=3
    )
    sys.modules[old] = importlib.import_module(new)
