"""Checkpoints and ``--resume`` of ``quadgym-compare`` (every backend): the latest and the best checkpoint
are written with their descriptions, and a run cut off after a checkpoint and resumed finishes with the same env
steps as its budget and a model that loads; resuming twice from the same checkpoint gives the same model and
rows."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from quadgym.train import compare, saved

SCRIPT = Path(sys.executable).with_name("quadgym-compare")

CASES = {
    # SB3 PPO collects 1024 env steps per rollout on 4 envs; the fast backend 2048 per update on 64 envs.
    "sb3": (["--steps", "4096", "--n-envs", "4", "--checkpoint-every", "2000"], "ppo-direct", ".zip"),
    "fast": (["--steps", "20000", "--n-envs", "64", "--checkpoint-every", "8000"], "ppo-fast-direct", ".pt"),
    # RLlib's PPO: one EnvRunner of 16 envs, 16 steps each, so 256 env steps per training iteration.
    "rllib": (["--steps", "2048", "--n-envs", "16", "--checkpoint-every", "1000"], "ppo-rllib-direct", ".pt"),
}
NEEDS = {"sb3": "stable_baselines3", "fast": "skrl", "rllib": "ray.rllib"}


def _compare(out: Path, backend: str, *extra: str) -> None:
    args, _, _ = CASES[backend]
    cmd = [SCRIPT, "--backend", backend, *args, "--eval-refs", "1", "--no-paper", "--no-plots", *extra]
    done = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]


def _rows(out: Path, method: str) -> list[dict[str, str]]:
    with (out / "episodes.csv").open() as fh:
        return [r for r in csv.DictReader(fh) if r["method"] == method]


@pytest.mark.parametrize("backend", sorted(CASES))
def test_a_run_cut_off_after_a_checkpoint_resumes_to_its_budget_reproducibly(backend, tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip(NEEDS[backend])
    _, method, ext = CASES[backend]
    out = tmp_path / "run"
    _compare(out, backend, "--eval-every", "1000", "--val-refs", "2")
    models = out / "models"
    budget = json.loads((models / f"{method}.json").read_text())["steps_done"]
    last = json.loads((models / f"{method}-last.json").read_text())
    best = json.loads((models / f"{method}-best.json").read_text())
    assert 0 < last["steps_done"] < budget and 0 < best["steps_done"] <= budget
    assert saved.load(models / f"{method}-best{ext}").method == method
    # Cut off after the last checkpoint: the final model never written.
    (models / f"{method}{ext}").unlink()
    (models / f"{method}.json").unlink()
    twin = tmp_path / "twin"
    shutil.copytree(out, twin)
    _compare(out, backend, "--resume")
    _compare(twin, backend, "--resume")
    resumed = []
    for folder in (out, twin):
        meta = json.loads((folder / "models" / f"{method}.json").read_text())
        resumed.append(meta["steps_done"])
        assert saved.load(folder / "models" / f"{method}{ext}").method == method
    if backend == "rllib":
        # An RLlib iteration samples at least its batch, more where episodes end inside it: the resumed run stops
        # at the first iteration past --steps, the same for both resumes, not at the uninterrupted run's count.
        assert resumed[0] == resumed[1] >= meta["steps"] and budget >= meta["steps"]
    else:
        assert resumed == [budget, budget]
    if backend != "sb3":
        import torch

        state = torch.load(models / f"{method}.pt", weights_only=True)
        assert state["steps_done"] == resumed[0]
    # The resumed part is reproducible: the same checkpoint and seed give the same policy.
    assert _rows(out, method) == _rows(twin, method) and len(_rows(out, method)) == 1
    # A finished run resumed again is evaluated as saved, not trained further.
    _compare(twin, backend, "--resume")
    assert json.loads((twin / "models" / f"{method}.json").read_text())["steps_done"] == resumed[1]
    assert _rows(twin, method) == _rows(out, method)


def test_bad_checkpoint_options_are_clear_errors(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert compare.main(["--checkpoint-every", "-5", "--out", str(tmp_path)]) == 2
    assert "invalid checkpoint_every=-5" in capsys.readouterr().err
    assert compare.main(["--resume", "--load", "x.zip", "--out", str(tmp_path)]) == 2
    assert "not both" in capsys.readouterr().err


def test_an_rllib_resume_from_another_training_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    torch = pytest.importorskip("torch")
    path = tmp_path / "ppo-rllib-direct-last.pt"
    base = {"format": saved.RLLIB_FORMAT, "algo": "ppo", "env_id": "quadgym/Track-v0", "seed": 0, "state_dict": {}}
    torch.save({**base, "env_kwargs": {"action_mode": "thrust_accel"}, "learner": {"weights_seq_no": 1}}, path)
    assert compare._rllib_checkpoint(path, "ppo", {"action_mode": "thrust_accel"}) == {"weights_seq_no": 1}
    with pytest.raises(compare.ConfigError, match="it trained ppo on quadgym/Track-v0"):
        compare._rllib_checkpoint(path, "sac", {"action_mode": "thrust_accel"})
    with pytest.raises(compare.ConfigError, match="it trained with the options"):
        compare._rllib_checkpoint(path, "ppo", {"action_mode": "residual"})
    torch.save({**base, "env_kwargs": {}}, path)  # the weights alone: nothing to resume
    with pytest.raises(compare.ConfigError, match="not an RLlib checkpoint of quadgym-compare"):
        compare._rllib_checkpoint(path, "ppo", {})
