"""Statistics over training seeds (``quadgym.train.stats``, ``quadgym-compare --seeds N``): the estimates are
rliable's own on fixed data, episodes are arranged runs × tasks, a missing metric is not dropped silently, and
``--seeds 2`` runs end to end on every backend."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from quadgym.train import compare, stats

pytest.importorskip("rliable")

SCRIPT = Path(sys.executable).with_name("quadgym-compare")

# Fixed scores: 5 runs × 4 tasks for one method, 3 × 4 for another (stratified: the runs per task differ).
FIXED = {
    "a": np.array(
        [[0.1, 0.4, 0.2, 0.9], [0.3, 0.5, 0.1, 0.7], [0.2, 0.6, 0.4, 0.8], [0.5, 0.2, 0.3, 1.2], [0.4, 0.3, 0.2, 0.6]]
    ),
    "b": np.array([[1.0, 2.0, 0.5, 0.7], [0.9, 1.5, 0.8, 0.6], [1.2, 1.1, 0.4, 0.9]]),
}


def test_the_estimates_are_rliables_own_on_fixed_data() -> None:
    from rliable import library, metrics

    np.random.seed(11)
    outside = np.random.get_state()[1].copy()
    ours = stats.interval_estimates(FIXED, reps=500, seed=3)
    # The global generator that rliable's bootstrap draws from is left as it was.
    np.testing.assert_array_equal(np.random.get_state()[1], outside)
    np.random.seed(3)
    points, intervals = library.get_interval_estimates(
        FIXED, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=500, confidence_interval_size=0.95
    )
    import scipy.stats

    for k, m in FIXED.items():
        iqm, lo, hi = ours[k]
        assert iqm == points[k][0] == scipy.stats.trim_mean(m, 0.25, axis=None)
        assert (lo, hi) == (intervals[k][0][0], intervals[k][1][0])
        assert lo < iqm < hi
    # Reproducible: the bootstrap's generator is seeded.
    assert stats.interval_estimates(FIXED, reps=500, seed=3) == ours
    means = stats.interval_estimates(FIXED, reps=500, seed=3, aggregate="mean")
    np.random.seed(3)
    points, intervals = library.get_interval_estimates(
        FIXED, lambda x: np.array([metrics.aggregate_mean(x)]), reps=500, confidence_interval_size=0.95
    )
    for k in FIXED:
        assert means[k] == (points[k][0], intervals[k][0][0], intervals[k][1][0])


def test_performance_profiles_count_scores_at_or_below_a_threshold_for_errors() -> None:
    taus = np.array([0.15, 0.45, 1.0, 5.0])
    profiles, cis = stats.performance_profiles(FIXED, taus, lower_is_better=True, reps=200)
    for k, m in FIXED.items():
        np.testing.assert_array_equal(profiles[k], [np.mean(m <= t) for t in taus])
        assert cis[k].shape == (2, len(taus))
        assert np.all(cis[k][0] <= profiles[k] + 1e-12) and np.all(profiles[k] <= cis[k][1] + 1e-12)
    higher, _ = stats.performance_profiles(FIXED, taus, lower_is_better=False, reps=200)
    np.testing.assert_array_equal(higher["a"], [np.mean(FIXED["a"] > t) for t in taus])


def _episodes(values: dict[tuple[str, int, int], float]) -> list[compare.Episode]:
    return [
        compare.Episode(method, "heldout", task, {"rmse_x_m": v, "success": float(v < 1)}, run=run)
        for (method, run, task), v in values.items()
    ]


def test_episodes_become_runs_by_tasks_and_a_missing_metric_shows() -> None:
    values = {("ppo", r, t): 0.1 * (r + 1) + t for r in (7, 8) for t in (10_001, 10_000)}
    values |= {("pid", 0, 10_000): 0.05, ("pid", 0, 10_001): math.nan}
    episodes = _episodes(values)
    m = stats.score_matrices(episodes, "heldout", "rmse_x_m")
    np.testing.assert_allclose(m["ppo"], [[0.8 + 10_000, 0.8 + 10_001], [0.9 + 10_000, 0.9 + 10_001]])
    rows = {(r["method"], r["metric"]): r for r in stats.seed_statistics(episodes, ("rmse_x_m", "success"), reps=100)}
    pid = rows[("pid", "rmse_x_m")]
    assert (pid["runs"], pid["tasks"], pid["missing"]) == (1, 2, 1)
    assert math.isnan(pid["estimate"]) and pid["mean"] == 0.05
    assert (rows[("pid", "success")]["aggregate"], rows[("pid", "success")]["estimate"]) == ("mean", 0.5)
    assert rows[("ppo", "rmse_x_m")]["missing"] == 0
    # Runs that flew different episodes cannot be compared cell by cell.
    with pytest.raises(compare.ConfigError, match="did not all fly the same"):
        stats.score_matrices(episodes[1:], "heldout", "rmse_x_m")


def test_seeds_zero_is_one_line_and_exit_2(tmp_path) -> None:  # type: ignore[no-untyped-def]
    done = subprocess.run([SCRIPT, "--seeds", "0", "--out", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "quadgym-compare: error: invalid seeds=0; expected a positive integer"
    ], done.stderr


#: A tag each backend writes itself, beside the rollout means that all of them write.
OWN_TAG = {
    "sb3": "time/fps",
    "fast": "Loss / Policy loss",
    "rllib": "learners/default_policy/policy_loss",
    "native": "time/fps",
}

BACKENDS = {
    "sb3": ["--steps", "512", "--n-envs", "4"],
    "fast": ["--steps", "20000", "--n-envs", "64"],
    "rllib": ["--steps", "1024", "--n-envs", "16"],
    "native": ["--steps", "20000", "--n-envs", "16"],
}


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_two_seeds_per_backend_report_runs_by_tasks_and_log_to_tensorboard(backend, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Also the TensorBoard layout: ``OUT/tb/<name>/`` per trained policy, with the rollout means every backend
    writes and one of the backend's own tags, read back with TensorBoard's event reader."""
    if backend == "sb3":
        pytest.importorskip("stable_baselines3")
    elif backend in ("fast", "native"):  # native: its model is a fast-backend checkpoint
        pytest.importorskip("skrl")
    else:
        pytest.importorskip("ray.rllib")
    out = tmp_path / backend
    cmd = [SCRIPT, "--backend", backend, "--seeds", "2", "--seed", "5", "--eval-refs", "2", "--no-paper"]
    done = subprocess.run([*cmd, *BACKENDS[backend], "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    method = {
        "sb3": "ppo-direct",
        "fast": "ppo-fast-direct",
        "rllib": "ppo-rllib-direct",
        "native": "ppo-native-direct",
    }[backend]
    with (out / "stats.csv").open() as fh:
        rows = [r for r in csv.DictReader(fh) if r["method"] == method and r["set"] == "heldout"]
    assert {r["metric"] for r in rows} == set(stats.STATS_METRICS)
    assert all((r["runs"], r["tasks"]) == ("2", "2") for r in rows)
    with (out / "episodes.csv").open() as fh:
        runs = {(r["run"], r["seed"]) for r in csv.DictReader(fh) if r["method"] == method}
    assert runs == {(r, s) for r in ("5", "6") for s in ("10000", "10001")}
    doc = json.loads((out / "results.json").read_text())
    assert [(t["method"], t["seed"]) for t in doc["training"]] == [(method, 5), (method, 6)]
    assert (out / "plots" / "profiles_heldout.png").stat().st_size > 10_000
    assert "IQM [95 % CI], success: mean" in (out / "table.txt").read_text()
    pytest.importorskip("tensorboard")
    from quadgym.train._tracking import ROLLOUT_TAGS
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    assert sorted(p.name for p in (out / "tb").iterdir()) == [f"{method}-seed5", f"{method}-seed6"]
    events = EventAccumulator(str(out / "tb" / f"{method}-seed5"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {*ROLLOUT_TAGS, OWN_TAG[backend]} <= tags, sorted(tags)
    assert all(0.0 <= e.value <= 1.0 for e in events.Scalars("rollout/success_rate"))

    # --load of the two saved policies reproduces their evaluation rows exactly, each under its method and seed.
    suffix = ".zip" if backend == "sb3" else ".pt"
    models = [str(out / "models" / f"{method}-seed{k}{suffix}") for k in (5, 6)]
    again = tmp_path / f"{backend}-loaded"
    cmd = [SCRIPT, "--load", *models, "--eval-refs", "2", "--no-paper", "--no-plots", "--out", str(again)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]

    def policy_rows(folder: Path) -> list[dict[str, str]]:
        with (folder / "episodes.csv").open() as fh:
            return [r for r in csv.DictReader(fh) if r["method"] == method]

    assert policy_rows(again) == policy_rows(out) and len(policy_rows(out)) == 4
