"""The paper's experts, callable from Python; the control laws run in Rust (``quadgym._core.Expert``).

Keyword arguments are the Rust config fields (``baselines/src/controllers``), e.g.
``AfPdSmc(gain_spread=0.2, nominal={"mass_kg": 1.5})``; unknown ones raise :class:`quadgym.errors.ConfigError`.

>>> import numpy as np, quadgym
>>> expert = quadgym.experts.AfPdSmc()
>>> state = np.zeros(12); state[2] = 2.0
>>> reference = np.zeros(12); reference[2] = 2.0
>>> u = expert(state, reference, t=0.0)
>>> round(float(u[0]), 3)   # hover thrust m g
14.715
"""

from __future__ import annotations

import json
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from quadgym import _core

__all__ = ["APdSmc", "AfPdSmc", "Expert", "Pid", "Smc", "make_expert"]


class Expert:
    """Base class: a Rust controller behind a plain Python object."""

    kind: ClassVar[str] = ""

    def __init__(self, **config: Any) -> None:
        self._config = {"type": self.kind, **config}
        self._internal = _core.Expert(json.dumps(self._config))

    @property
    def name(self) -> str:
        """The controller's name."""
        return self._internal.name

    def reset(self) -> None:
        """Forgets filters and integrators."""
        self._internal.reset()

    def __call__(self, state: Any, reference: Any, t: float = 0.0) -> NDArray[np.float64]:
        """(u3, u4, u5, u6) for a state (12,) and a reference (12,) as ``env.unwrapped.state`` / ``.reference``."""
        return self._internal(float(t), np.asarray(state, dtype=np.float64), np.asarray(reference, dtype=np.float64))

    def internals(self) -> dict[str, object]:
        """e, ė, s, k_p, k_d, switching term and command per channel, and θ_d, φ_d, of the last call."""
        return self._internal.internals()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._internal.config_json()})"


class Smc(Expert):
    """Classical sliding-mode control (docs/paper.md §2)."""

    kind = "smc"


class APdSmc(Expert):
    """Adaptive PD-sliding-mode control with hard-switching gains (Eq. 18-19)."""

    kind = "a-pd-smc"


class AfPdSmc(Expert):
    """Adaptive fuzzy PD-sliding-mode control (section 3.3, Table 1)."""

    kind = "af-pd-smc"


class Pid(Expert):
    """Cascaded PID reference."""

    kind = "pid"


def make_expert(name: str, **config: Any) -> Expert:
    """An expert by name: "smc", "a-pd-smc", "af-pd-smc" or "pid"."""
    classes = {c.kind: c for c in (Smc, APdSmc, AfPdSmc, Pid)}
    if name not in classes:
        from quadgym.errors import ConfigError

        raise ConfigError(f"unknown expert {name!r}; allowed values: {', '.join(map(repr, classes))}")
    return classes[name](**config)
