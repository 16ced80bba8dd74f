"""Deprecated alias of :mod:`quadgym.train.fast`, kept for one release (removed in quadgym 0.3): importing it
warns once and then *is* the new module."""

from quadgym._moved import alias

alias(__name__, "quadgym.train.fast")
