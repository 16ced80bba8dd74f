"""Deprecated alias of :mod:`quadgym.train.compare`, kept for one release (removed in quadgym 0.3): importing it
warns once and then *is* the new module; ``python -m quadgym.compare`` runs the command with the same warning."""

import sys

if __name__ == "__main__":
    import warnings

    warnings.warn(
        "quadgym.compare moved to quadgym.train.compare; the old path will be removed in quadgym 0.3",
        DeprecationWarning,
        stacklevel=1,
    )
    from quadgym.train.compare import main

    sys.exit(main())
else:
    from quadgym._moved import alias

    alias(__name__, "quadgym.train.compare")
