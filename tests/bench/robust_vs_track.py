"""``quadgym/Robust-v0`` against ``quadgym/Track-v0`` in the same run: ``python tests/bench/robust_vs_track.py``
(after ``make py-develop``).

``gymnasium.make_vec(id, num_envs=1024)`` (the native batch) at each id's defaults (100 Hz control over 1 kHz
physics, autoresets), stepped with actions in [-0.05, 0.05], 2 threads. The rows are interleaved over ``--reps``
repetitions and the medians reported, so that both ids see the same machine state. Two more rows split Robust-v0's
cost: ``Track-v0`` on the rigid body in ``rotor_speeds`` mode (the model and mode alone), and ``Robust-v0`` without
its delays and sensor model. Target (the sim-to-real issue): Robust-v0 at most 25 % slower than Track-v0.
"""

from __future__ import annotations

import argparse
import statistics
from typing import Any

import quadgym
from bench_env import bench_vector  # this folder's make_vec timing loop (the script's folder is on sys.path)
from quadgym import _core

CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "Track-v0": ("quadgym/Track-v0", {}),
    "Robust-v0": ("quadgym/Robust-v0", {}),
    "Track-v0, rigid body, rotor_speeds": ("quadgym/Track-v0", {"model": "rigid_body", "action_mode": "rotor_speeds"}),
    "Robust-v0 without delays and sensor": (
        "quadgym/Robust-v0",
        {"action_delay_steps": 0, "observation_delay_steps": 0, "sensor": {}},
    ),
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    runs: dict[str, list[float]] = {name: [] for name in CASES}
    for _ in range(a.reps):
        for name, (env_id, kwargs) in CASES.items():
            runs[name].append(bench_vector(env_id, a.num_envs, a.steps, a.threads, **kwargs))
    med = {name: statistics.median(v) for name, v in runs.items()}
    print(
        f"quadgym {quadgym.__version__}, {a.threads} threads, SIMD {_core._simd_level()}, {a.num_envs} envs, "
        f"medians of {a.reps}"
    )
    for name, v in med.items():
        print(f"{name:<40} {v:>12,.0f} env-steps/s   {v / med['Track-v0']:>5.2f} x Track-v0")
    slower = 100 * (1 - med["Robust-v0"] / med["Track-v0"])
    verdict = "met" if slower <= 25 else "missed"
    print(f"Robust-v0 is {slower:.1f} % slower than Track-v0 (target <= 25 %: {verdict})")


if __name__ == "__main__":
    main()
