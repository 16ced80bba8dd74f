"""``quadgym.evaluate``: a trained policy (or a saved model of any backend) on the comparison's evaluation sets,
with the experts beside it, as the same metrics table ``quadgym-compare`` writes.

    import quadgym
    result = quadgym.evaluate("runs/compare/models/ppo-direct.zip", sets=["heldout"], episodes=10)
    print(result.table)

The episodes, their metrics and the success rule are the comparison's own (``quadgym.train.compare``): the
held-out references ``10_000 + i``, the paper's scenarios A and B through ``quadgym/PaperArc-v0`` (the experts'
paper rows are the benchmark's), or for ``quadgym/Robust-v0`` the held-out vehicles and the fixed Crazyflie and
paper vehicles. No training package is needed to evaluate a callable; a saved model needs its backend's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadgym.errors import ConfigError, positive_int

__all__ = ["Evaluation", "evaluate"]

#: The env ids :func:`evaluate` flies, and the sets of each.
SETS = {
    "quadgym/Track-v0": ("heldout", "paper-a", "paper-b"),
    "quadgym/Robust-v0": ("heldout", "heldout-undelayed", "crazyflie", "paper-vehicle"),
}


@dataclass
class Evaluation:
    """What :func:`evaluate` returns: one row per method and set (``quadgym-compare``'s ``results.csv`` rows: the
    means over the set's episodes), every episode (``method``, ``set``, ``seed``, ``metrics``) and the printed
    table."""

    rows: list[dict[str, Any]]
    episodes: list[Any]
    table: str


class _Callable:
    """A plain ``obs -> action`` function as a policy with ``predict``."""

    def __init__(self, act: Callable[[Any], Any]) -> None:
        self._act = act

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        return np.asarray(self._act(observation), dtype=np.float32), None


def evaluate(
    policy: Any,
    env_id: str = "quadgym/Track-v0",
    sets: Sequence[str] | None = None,
    *,
    episodes: int = 10,
    env_kwargs: dict[str, Any] | None = None,
    experts: bool = True,
    name: str | None = None,
    gain_spread: float = 0.02,
    progress: bool | None = None,
) -> Evaluation:
    """Flies ``policy`` on ``env_id``'s evaluation sets (all of :data:`SETS`' by default, or those named) with
    ``episodes`` held-out episodes, and (``experts``) the four experts on the same episodes.

    ``policy`` is anything with ``predict(obs, deterministic=True)`` (stable-baselines3 models, the fast backend's
    and RLlib's policies), a function ``obs -> action``, or the path of a saved model of any backend
    (:func:`quadgym.train.saved.load`, which reads it without running code from the file). ``env_kwargs`` are the
    env's options for the policy (default: a saved model's own, without the training-only start spreads of
    :data:`quadgym.train.compare.TRAINING_ONLY_OPTIONS`; else ``thrust_accel`` on Track-v0);
    ``name`` its rows' method (default: a saved model's method, else ``policy``). ``progress``: a bar over the
    episodes on stderr (None: when stderr is a terminal).
    """
    from quadgym.train import compare

    if env_id not in SETS:
        raise ConfigError(f"invalid env_id={env_id!r}; evaluate flies {', '.join(map(repr, SETS))}")
    chosen = list(SETS[env_id] if sets is None else sets)
    unknown = [s for s in chosen if s not in SETS[env_id]]
    if unknown or not chosen:
        raise ConfigError(
            f"invalid sets={sets!r} for {env_id}; allowed: {', '.join(map(repr, SETS[env_id]))} (at least one)"
        )
    positive_int("episodes", episodes)
    seed = 0
    if isinstance(policy, (str, Path)):
        from quadgym.train import saved

        loaded = saved.load(policy, env_id)
        if loaded.env_id != env_id:
            raise ConfigError(f"{str(policy)!r} was trained on {loaded.env_id}, not {env_id}")
        if env_kwargs is None:
            # The task it was trained on (its action mode, a yaw task's observation), without the training's
            # start spreads: the episodes the experts fly.
            env_kwargs = compare.evaluation_kwargs(loaded.env_kwargs)
        name, seed, policy = name or loaded.method, loaded.seed, loaded.policy
    elif not hasattr(policy, "predict"):
        if not callable(policy):
            raise ConfigError(
                f"policy must have predict(obs), be a function obs -> action or a model path; got {policy!r}"
            )
        policy = _Callable(policy)
    if env_kwargs is None:
        env_kwargs = {} if env_id == "quadgym/Robust-v0" else {"action_mode": "thrust_accel"}
    trained = [compare.Trained(name or "policy", "", dict(env_kwargs), policy, [], math.nan, seed=seed)]
    if env_id == "quadgym/Robust-v0":
        eps = compare.evaluate_robust(trained, episodes, gain_spread, sets=chosen, experts=experts, progress=progress)
    else:
        mode = "residual" if compare._action_mode(env_id, env_kwargs) == "residual" else "direct"
        eps = compare.evaluate(trained, episodes, mode, gain_spread, sets=chosen, experts=experts, progress=progress)
    rows = compare.summarise(eps)
    return Evaluation(rows, eps, compare._table(rows))
