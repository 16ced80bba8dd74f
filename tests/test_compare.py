"""quadgym-compare: a small end-to-end run (PPO, 2,048 steps on 4 envs, 2 held-out references), and the expert
rows against the benchmark command's own results."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from quadgym.train import compare

pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("compare")
    result = compare.run(
        algos=("ppo",), steps=2048, n_envs=4, seed=0, eval_refs=2, out=out, mcap=str(out / "eval.mcap"), video=True
    )
    return out, result


def test_video_films_each_methods_first_heldout_episode_whole(smoke) -> None:  # type: ignore[no-untyped-def]
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out, result = smoke
    first = {e.method: e for e in reversed(result.episodes) if e.set == "heldout"}
    assert set(first) == {"ppo-direct", *compare.EXPERTS}
    for method, episode in first.items():
        assert episode.seed == compare.HELDOUT_SEED
        video = out / "videos" / method / "heldout-episode-0.mp4"
        decoded, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
        # The reset's frame and one per step of the episode (10 ms control steps).
        assert decoded == round(episode.metrics["flown_secs"] / 0.01) + 1, method
    assert sorted(p.name for p in (out / "videos").iterdir()) == sorted(first)


def test_the_table_has_every_method_set_and_metric(smoke) -> None:  # type: ignore[no-untyped-def]
    out, result = smoke
    methods = {"ppo-direct", *compare.EXPERTS}
    assert {(r["method"], r["set"]) for r in result.rows} == {
        (m, s) for m in methods for s in ("heldout", "paper-a", "paper-b")
    }
    for row in result.rows:
        assert set(compare.METRICS) <= set(row)
        assert row["episodes"] == (2 if row["set"] == "heldout" else 1)
        assert math.isfinite(row["success"]) and row["flown_secs"] > 0
        if row["method"] in compare.EXPERTS:
            # The experts fly whole episodes, so every docs/paper.md §4 metric is defined.
            for key in ("rmse_x_m", "rmse_z_m", "max_error_m", "tv_u3", "angular_effort"):
                assert math.isfinite(row[key]), (row["method"], row["set"], key)
        if row["set"] == "heldout" or row["method"] == "ppo-direct":
            assert math.isfinite(row["return"]), "every env-evaluated episode has a return"
    # A 2,048-step PPO crashes early: an episode shorter than the metric window has NaN metrics, not zeros.
    ppo = [e for e in result.episodes if e.method == "ppo-direct"]
    for e in ppo:
        if e.metrics["flown_secs"] <= compare.METRIC_WINDOW_START_SECS:
            assert math.isnan(e.metrics["rmse_x_m"]) and e.metrics["success"] == 0
    assert "ppo-direct" in result.table and "af-pd-smc" in result.table
    doc = json.loads((out / "results.json").read_text())
    assert doc["steps"] == 2048 and doc["heldout_seeds"] == [10_000, 10_001]
    assert doc["training"][0]["wall_secs"] > 0
    for name in ("results.csv", "episodes.csv", "table.txt", "curves/ppo-direct.csv", "models/ppo-direct.zip"):
        assert (out / name).is_file(), name
    for name in ("learning_curves.svg", "tracking_error_heldout.svg", "tracking_error_paper-a.svg"):
        text = (out / "plots" / name).read_text(encoding="utf-8")
        assert text.startswith("<svg ") and "<polyline" in text and text.endswith("</svg>\n"), name
    curve = np.loadtxt(out / "curves" / "ppo-direct.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(curve) > 0 and np.all(np.diff(curve[:, 0]) >= 0), "episode returns by increasing timestep"


def test_the_evaluation_episodes_are_recorded_per_method(smoke) -> None:  # type: ignore[no-untyped-def]
    from quadgym.logs import read_mcap_metadata

    out, _ = smoke
    heldout = read_mcap_metadata(out / "eval-ppo-direct-heldout.mcap")
    assert [(m["controller"], m["scenario"]) for _, m in heldout] == [("ppo-direct", "track")] * 2
    (paper,) = read_mcap_metadata(out / "eval-ppo-direct-paper-a.mcap")
    assert paper[1]["scenario"] == "paper-a"
    assert len(read_mcap_metadata(out / "eval-af-pd-smc-heldout.mcap")) == 2
    # The experts' paper rows come from the benchmark, not from env episodes.
    assert not (out / "eval-af-pd-smc-paper-a.mcap").exists()


def test_bad_arguments_are_clear_errors(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from quadgym.errors import ConfigError

    with pytest.raises(ConfigError, match="steps"):
        compare.run(algos=("ppo",), steps=0, out=tmp_path)
    with pytest.raises(ConfigError, match="unknown algorithm 'td3'"):
        compare.run(algos=("td3",), out=tmp_path)
    with pytest.raises(ConfigError, match="mode"):
        compare.run(mode="hybrid", out=tmp_path)
    assert compare.main(["--steps", "0", "--out", str(tmp_path)]) == 2


def test_the_saved_model_reloads_and_gives_the_same_actions(smoke) -> None:  # type: ignore[no-untyped-def]
    from stable_baselines3 import PPO

    out, result = smoke
    trained = result.trained[0].model
    loaded = PPO.load(out / "models" / "ppo-direct.zip", device="cpu")
    env = gym.make("quadgym/Track-v0")
    obs, _ = env.reset(seed=compare.HELDOUT_SEED)
    for _ in range(50):
        a, _ = trained.predict(obs, deterministic=True)
        b, _ = loaded.predict(obs, deterministic=True)
        np.testing.assert_array_equal(a, b)
        obs, *_ = env.step(a)


def test_expert_rows_equal_the_benchmark_commands_rows(smoke, paper_run) -> None:  # type: ignore[no-untyped-def]
    _, result = smoke
    root, _ = paper_run
    bench = json.loads((root / "runs" / "paper" / "results.json").read_text())
    checked = 0
    for run in bench:
        if run["plant_mass_kg"] != 1.5 or run["gain_spread"] not in (0.0, 0.02):
            continue
        ours = next(e for e in result.episodes if e.method == run["controller"] and e.set == run["scenario"]).metrics
        theirs = compare._flatten(run["metrics"], float("nan"), False)
        for key in compare.METRICS:
            if key == "return":
                assert math.isnan(ours[key]), "the benchmark has no RL reward"
                continue
            if key == "flown_secs":
                assert ours[key] == 60.0, "the paper scenarios last 60 s"
                continue
            assert ours[key] == pytest.approx(theirs[key], abs=1e-9, nan_ok=True), (run["controller"], key)
        checked += 1
    assert checked == 8, "4 experts × paper A and B"


def test_the_robust_comparison_flies_every_method_on_every_vehicle_set(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from quadgym.errors import ConfigError

    result = compare.run(algos=("ppo",), steps=512, n_envs=4, eval_refs=2, out=tmp_path, plots=False, task="robust")
    cells = {(r["method"], r["set"]): r for r in result.rows}
    for method in ("ppo-robust", *compare.EXPERTS):
        for set_name in compare.ROBUST_SETS:
            row = cells[(method, set_name)]
            assert row["episodes"] == 2 and row["flown_secs"] > 0, (method, set_name)
    meta = json.loads((tmp_path / "results.json").read_text())
    assert meta["env"] == "quadgym/Robust-v0"
    with pytest.raises(ConfigError, match="--env robust"):
        compare.run(algos=("ppo",), backend="rllib", out=tmp_path, task="robust")
    with pytest.raises(ConfigError, match="--env robust"):
        compare.run(algos=("ppo",), mode="residual", out=tmp_path, task="robust")
    with pytest.raises(ConfigError, match="env"):
        compare.run(out=tmp_path, task="hover")
