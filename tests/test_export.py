"""quadgym.export: a fast-backend policy as ONNX and C99, each checked against the torch policy it came from."""

from __future__ import annotations

import ctypes
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("skrl", reason="export reads fast-backend checkpoints: needs quadgym[fast]")
onnx = pytest.importorskip("onnx", reason="needs quadgym[export]")
ort = pytest.importorskip("onnxruntime", reason="needs quadgym[export]")

from quadgym import export  # noqa: E402
from quadgym.errors import ConfigError  # noqa: E402
from quadgym.train.compare import HELDOUT_SEED  # noqa: E402
from quadgym.train.fast import load_policy, train_ppo  # noqa: E402

ENV = "quadgym/Track-v0"
KWARGS = {"action_mode": "thrust_accel"}
TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A short fast-backend run, its exports, and 10,000 observations from rollouts of its policy."""
    root = tmp_path_factory.mktemp("export")
    checkpoint = root / "policy.pt"
    train_ppo(ENV, 64 * 32 * 4, 64, 0, KWARGS, checkpoint=checkpoint)
    written = export.export(checkpoint, root / "out")
    policy = load_policy(checkpoint)
    env = gym.make_vec(ENV, num_envs=100, **KWARGS)
    obs, _ = env.reset(seed=1)
    seen = []
    for _ in range(100):
        seen.append(obs.copy())
        action, _ = policy.predict(obs)
        obs, *_ = env.step(action)
    env.close()
    observations = np.concatenate(seen).astype(np.float32)
    return {
        "checkpoint": checkpoint,
        "written": written,
        "policy": policy,
        "observations": observations,
        "torch": policy.predict(observations)[0],
        "root": root,
    }


def c_policy(trained: dict[str, Any]) -> Any:
    """The exported C policy compiled (strict C99, warnings as errors) into a shared library, its entry point."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler (cc or gcc) on PATH")
    lib = trained["root"] / "libpolicy.so"
    if not lib.exists():
        flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC"]
        subprocess.run([cc, *flags, str(trained["written"]["c"]), "-o", str(lib), "-lm"], check=True)
    act = ctypes.CDLL(str(lib)).quadgym_policy_act
    act.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    act.restype = ctypes.c_int
    return act


def run_c(act: Any, observations: np.ndarray, action_size: int) -> tuple[np.ndarray, list[int]]:
    observations = np.ascontiguousarray(observations, dtype=np.float32)
    out = np.empty((len(observations), action_size), np.float32)
    codes = [act(o.ctypes.data, a.ctypes.data) for o, a in zip(observations, out, strict=True)]
    return out, codes


def test_the_onnx_graph_gives_torchs_actions_on_10000_rollout_observations(trained: dict[str, Any]) -> None:
    observations = trained["observations"]
    assert observations.shape[0] == 10_000
    session = ort.InferenceSession(str(trained["written"]["onnx"]), providers=["CPUExecutionProvider"])
    (got,) = session.run(None, {"observation": observations})
    assert got.shape == trained["torch"].shape
    assert np.abs(got - trained["torch"]).max() <= TOLERANCE
    # The policy's actions are not all clipped: the comparison covers the network, not only the clip bounds.
    assert np.mean(np.abs(trained["torch"]) < 1.0) > 0.1


def test_the_onnx_file_says_its_opset_env_options_layout_and_action_mode(trained: dict[str, Any]) -> None:
    model = onnx.load(str(trained["written"]["onnx"]))
    assert [o.version for o in model.opset_import if o.domain == ""] == [export.ONNX_OPSET]
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["quadgym.env_id"] == ENV
    assert meta["quadgym.action_mode"] == "thrust_accel"
    options = json.loads(meta["quadgym.options"])
    assert options["action_mode"] == "thrust_accel"
    layout = json.loads(meta["quadgym.observation_layout"])
    n = int(meta["quadgym.observation_size"])
    assert n == trained["observations"].shape[1]
    assert layout[0]["start"] == 0 and layout[-1]["start"] + layout[-1]["length"] == n
    assert "position error" in layout[0]["content"] and layout[0]["unit"] == "m"
    assert float(meta["quadgym.control_dt_secs"]) == pytest.approx(0.01)
    assert [i.name for i in model.graph.input] == ["observation"]
    assert [o.name for o in model.graph.output] == ["action"]


def test_the_c_policy_gives_torchs_actions_on_the_same_observations(trained: dict[str, Any]) -> None:
    act = c_policy(trained)
    got, codes = run_c(act, trained["observations"], trained["torch"].shape[1])
    assert set(codes) == {0}
    assert np.abs(got - trained["torch"]).max() <= TOLERANCE


def test_the_c_policy_returns_1_and_zeros_for_a_non_finite_observation(trained: dict[str, Any]) -> None:
    act = c_policy(trained)
    bad = trained["observations"][:3].copy()
    bad[0, 0], bad[1, 5], bad[2, -1] = np.nan, np.inf, -np.inf
    got, codes = run_c(act, bad, trained["torch"].shape[1])
    assert codes == [1, 1, 1]
    assert np.all(got == 0.0)


def test_the_c_files_are_self_contained_c99_with_const_weights(trained: dict[str, Any]) -> None:
    source = Path(trained["written"]["c"]).read_text()
    header = Path(trained["written"]["h"]).read_text()
    includes = sorted(line for line in source.splitlines() if line.startswith("#include"))
    assert includes == ['#include "quadgym_policy.h"', "#include <math.h>"]
    # No allocation and no static data but the constant weights (static RAM 0).
    assert "malloc" not in source and re.search(r"static (float|double) \w+\[", source) is None
    assert source.count("static const float") == 2 + 2 * 3  # normaliser, three layers
    assert "int quadgym_policy_act(" in header
    n = trained["observations"].shape[1]
    assert f"#define QUADGYM_POLICY_OBSERVATION_SIZE {n}" in header
    sizes = export.footprint(export.load_actor(trained["checkpoint"]))
    assert sizes["weights"] == 4 * (2 * n + (n * 64 + 64) + (64 * 64 + 64) + (64 * 4 + 4))
    assert sizes["stack"] == 2 * 4 * 64


def test_the_exports_fly_the_heldout_references_as_the_torch_policy_does(trained: dict[str, Any]) -> None:
    session = ort.InferenceSession(str(trained["written"]["onnx"]), providers=["CPUExecutionProvider"])
    act_c = c_policy(trained)
    policies = {
        "torch": lambda o: trained["policy"].predict(o)[0],
        "onnx": lambda o: session.run(None, {"observation": o[None].astype(np.float32)})[0][0],
        "c": lambda o: run_c(act_c, o[None], 4)[0][0],
    }
    outcomes: dict[str, list[tuple[bool, int]]] = {}
    for name, policy in policies.items():
        env = gym.make(ENV, **KWARGS)
        flown = []
        for seed in range(HELDOUT_SEED, HELDOUT_SEED + 3):
            obs, _ = env.reset(seed=seed)
            steps, terminated, truncated = 0, False, False
            while not (terminated or truncated):
                obs, _, terminated, truncated, _ = env.step(policy(obs))
                steps += 1
            flown.append((not terminated, steps))
        outcomes[name] = flown
        env.close()
    assert outcomes["onnx"] == outcomes["torch"]
    assert outcomes["c"] == outcomes["torch"]


def test_the_command_writes_the_files_and_says_their_footprint(trained: dict[str, Any], tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "quadgym.export", str(trained["checkpoint"]), "--out", str(tmp_path), "--name", "cf"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cf.c", "cf.h", "cf.onnx"]
    assert "action_mode=thrust_accel" in done.stdout and "bytes (flash)" in done.stdout
    assert "int cf_act(" in (tmp_path / "cf.h").read_text()


def test_bad_input_is_a_clear_error_naming_the_cause(trained: dict[str, Any], tmp_path: Path) -> None:
    checkpoint = trained["checkpoint"]
    with pytest.raises(ConfigError, match="does not exist"):
        export.export(tmp_path / "missing.pt", tmp_path)
    with pytest.raises(ConfigError, match=r"trained on 'quadgym/Track-v0', not on 'quadgym/Hover-v0'"):
        export.export(checkpoint, tmp_path, env_id="quadgym/Hover-v0")
    with pytest.raises(ConfigError, match=r"unknown export format 'tflite'; allowed: onnx, c"):
        export.export(checkpoint, tmp_path, formats=["onnx", "tflite"])
    with pytest.raises(ConfigError, match='"2fast" is no C identifier'):
        export.export(checkpoint, tmp_path, name="2fast")
    with pytest.raises(ConfigError, match="invalid ONNX opset 9"):
        export.export(checkpoint, tmp_path, opset=9)
    sb3 = tmp_path / "model.zip"
    sb3.write_bytes(b"PK")
    with pytest.raises(ConfigError, match="a stable-baselines3 model, which does not say its env: pass env_id"):
        export.export(sb3, tmp_path)
    with pytest.raises(ConfigError, match=r"cannot read .* as a stable-baselines3 model"):
        export.export(sb3, tmp_path, env_id=ENV)
    with pytest.raises(ConfigError, match=r"change the observation layout .* \(28 values in 6 segments there, 25"):
        export.export(checkpoint, tmp_path, env_kwargs={"lookahead_steps": 2})
    with pytest.raises(ConfigError, match=r"change the action mode .* \('thrust_accel' there, 'residual' with them\)"):
        export.export(checkpoint, tmp_path, env_kwargs={"action_mode": "residual"})
    with pytest.raises(ConfigError, match=r"is a folder .* pass env_id"):
        export.export(tmp_path, tmp_path)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="cannot read the checkpoint"):
        export.export(junk, tmp_path)
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(ConfigError, match="cannot write"):
        export.export(checkpoint, blocker / "out")
    assert not list(tmp_path.glob("*.onnx")) and not list(tmp_path.glob("*.c"))
    done = subprocess.run(
        [sys.executable, "-m", "quadgym.export", str(tmp_path / "missing.pt"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    assert "quadgym-export: error: checkpoint" in done.stderr and "does not exist" in done.stderr


class _Evil:
    def __reduce__(self) -> tuple[Any, tuple[str]]:
        return (print, ("this ran",))


def test_a_checkpoint_that_would_run_code_is_refused(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    import torch

    evil = tmp_path / "evil.pt"
    torch.save({"modules": _Evil()}, evil)
    with pytest.raises(ConfigError, match="could run code"):
        export.export(evil, tmp_path / "out")
    assert "this ran" not in capfd.readouterr().out
    assert not (tmp_path / "out").exists()


def test_the_c_policy_builds_for_the_crazyflies_cortex_m4f(trained: dict[str, Any]) -> None:
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip(
            "arm-none-eabi-gcc is not on PATH (make test installs Debian's gcc-arm-none-eabi where apt-get can; "
            "here it could not)"
        )
    mcu = export.mcu_footprint(trained["written"]["c"])
    weights = export.footprint(export.load_actor(trained["checkpoint"]))["weights"]
    # The weights are in flash, beside a little code and tanhf; nothing is static RAM; the frame is the buffers.
    assert weights < mcu["flash"] < weights + 8192
    assert mcu["ram"] == 0
    assert 2 * 4 * 64 <= mcu["stack"] < 1024
    with pytest.raises(ConfigError, match="not on PATH; on Debian: apt install gcc-arm-none-eabi"):
        export.mcu_footprint(trained["written"]["c"], compiler="no-such-arm-gcc")


@pytest.fixture(scope="module")
def sb3_models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Short SB3 PPO and SAC runs on the fixture's env, saved as SB3 saves them."""
    sb3 = pytest.importorskip("stable_baselines3")
    root = tmp_path_factory.mktemp("sb3")
    env = gym.make(ENV, **KWARGS)
    models = {}
    for name, algo, kwargs in (
        ("ppo", sb3.PPO, {"n_steps": 256, "batch_size": 64}),
        ("sac", sb3.SAC, {"learning_starts": 100, "batch_size": 64}),
    ):
        model = algo("MlpPolicy", env, seed=0, device="cpu", **kwargs)
        model.learn(512)
        model.save(root / f"{name}.zip")
        models[name] = model
    env.close()
    return {"root": root, "models": models}


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_an_sb3_model_exports_to_onnx_and_c_with_its_own_actions(
    algo: str, sb3_models: dict[str, Any], trained: dict[str, Any], tmp_path: Path
) -> None:
    model = sb3_models["models"][algo]
    written = export.export(sb3_models["root"] / f"{algo}.zip", tmp_path, env_id=ENV, env_kwargs=KWARGS)
    observations = trained["observations"]
    want, _ = model.predict(observations, deterministic=True)
    session = ort.InferenceSession(str(written["onnx"]), providers=["CPUExecutionProvider"])
    (got,) = session.run(None, {"observation": observations})
    assert np.abs(got - want).max() <= TOLERANCE
    meta = {p.key: p.value for p in onnx.load(str(written["onnx"])).metadata_props}
    assert meta["quadgym.source"] == f"sb3-{algo}" and meta["quadgym.env_id"] == ENV
    act = c_policy({"root": tmp_path, "written": written})
    got_c, codes = run_c(act, observations, want.shape[1])
    assert set(codes) == {0}
    assert np.abs(got_c - want).max() <= TOLERANCE


def test_an_sb3_model_of_another_env_is_a_clear_error(sb3_models: dict[str, Any], tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"maps 28 observations to 4 actions, but .* has 34 and 4 .*another env"):
        export.export(sb3_models["root"] / "ppo.zip", tmp_path, env_id=ENV, env_kwargs={**KWARGS, "lookahead_steps": 5})
    with pytest.raises(ConfigError, match="unknown env id 'quadgym/Nope-v0'"):
        export.export(sb3_models["root"] / "ppo.zip", tmp_path, env_id="quadgym/Nope-v0")
    done = subprocess.run(
        [
            *(sys.executable, "-m", "quadgym.export", str(sb3_models["root"] / "sac.zip"), "--out", str(tmp_path)),
            *("--env", ENV, "--env-options", json.dumps(KWARGS), "--format", "onnx"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "quadgym_policy.onnx").is_file() and not (tmp_path / "quadgym_policy.c").exists()
    bad = subprocess.run(
        [
            *(sys.executable, "-m", "quadgym.export", str(sb3_models["root"] / "sac.zip"), "--out", str(tmp_path)),
            *("--env", ENV, "--env-options", "[1]"),
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--env-options must be a JSON object" in bad.stderr


def test_the_installed_command_answers_version_and_help() -> None:
    import quadgym

    script = Path(sys.executable).with_name("quadgym-export")
    done = subprocess.run([script, "--version"], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == f"quadgym-export (quadgym) {quadgym.__version__}"
    done = subprocess.run([script, "--help"], capture_output=True, text=True, check=True)
    assert "--mcu-size" in done.stdout and "--env-options" in done.stdout
