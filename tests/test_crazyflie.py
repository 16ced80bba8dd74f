"""The C observation builder and the Crazyflie firmware target: the builder against the env's observation on every
model, the generated controller compiled against the firmware's headers and flown by the 1 kHz harness against the
same policy flown in Python, the Cortex-M4F build, and the errors."""

from __future__ import annotations

import ctypes
import itertools
import math
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import quadgym  # noqa: F401  (registers the ids)
from quadgym import _core, crazyflie, export
from quadgym.errors import ConfigError

#: The firmware headers for the tests: $CRAZYFLIE_FIRMWARE first, then the pinned snapshot beside the project.
VENDORED = Path(__file__).resolve().parents[1].parent / "shared" / "vendor" / "crazyflie-firmware"


def firmware() -> Path:
    """The firmware checkout, or a skip naming both places looked at."""
    try:
        return crazyflie.firmware_dir(VENDORED)
    except ConfigError as e:
        pytest.skip(f"{e} (the tests also look at the pinned snapshot {VENDORED})")


def cc() -> str:
    found = shutil.which("cc") or shutil.which("gcc")
    if found is None:
        pytest.skip("no C compiler (cc or gcc) on PATH")
    return found


def random_actor(env_id: str, options: dict[str, Any], width: int = 16, seed: int = 0) -> export.Actor:
    """An actor of random weights for an env (the C that is tested here does not depend on training)."""
    spec = export._spec(env_id, options)
    rng = np.random.default_rng(seed)
    n, a = spec.observation_size, spec.action_size
    sizes = [n, width, width, a]
    layers = tuple(
        export.Layer(
            (rng.standard_normal((o, i)) / math.sqrt(i)).astype(np.float32),
            (0.1 * rng.standard_normal(o)).astype(np.float32),
            "tanh" if k < 2 else "identity",
        )
        for k, (i, o) in enumerate(itertools.pairwise(sizes))
    )
    return export.Actor(
        env_id=env_id,
        options=spec.options(),
        source="test",
        obs_mean=np.zeros(n, np.float32),
        obs_scale=np.ones(n, np.float32),
        obs_clip=math.inf,
        layers=layers,
        observation_layout=spec.observation_layout(),
        control_dt_secs=spec.control_dt_secs,
    )


class Builder:
    """The exported observation builder of an env, compiled into a shared library."""

    def __init__(self, actor: export.Actor, folder: Path) -> None:
        _, c = export.write_c(actor, folder, "qg")
        lib = folder / "libqg.so"
        flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC"]
        subprocess.run([cc(), *flags, str(c), "-o", str(lib), "-lm"], check=True)
        self.lib = ctypes.CDLL(str(lib))
        self.lib.qg_observe.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self.lib.qg_observe.restype = ctypes.c_int
        options = actor.options
        self.h = int(options["lookahead_steps"])
        self.k = int(options["action_history"])
        self.a = actor.action_size
        self.n = actor.observation_size
        header = (folder / "qg.h").read_text()
        self.hover = float(export._define(folder / "qg.h", "QG_HOVER_THRUST_FRACTION"))
        assert "double position_in_world_m[3];" in header

    def observe(
        self,
        state: np.ndarray,
        reference: np.ndarray,
        ahead: np.ndarray,
        previous: np.ndarray,
        hover: float,
    ) -> tuple[np.ndarray, int]:
        """The builder's observation of an env state row (the struct is all doubles: a flat array, no padding)."""
        quaternion, rates = _core.body_frame_state(state)
        rows = np.zeros((max(self.h, 1), 3))
        rows[: self.h] = ahead
        parts = [state[0:3], state[6:9], quaternion, rates, reference[0:3], reference[3:6], rows.ravel()]
        flat = np.concatenate([*parts, previous.ravel(), [hover, reference[9]]]).astype(np.float64)
        out = np.zeros(self.n, np.float32)
        code = self.lib.qg_observe(flat.ctypes.data, out.ctypes.data)
        return out, code


@pytest.mark.parametrize(
    ("model", "extra"),
    [
        ("reduced", {}),
        ("full", {"observe_hover_thrust": True, "motor_time_constant_secs": 0.02}),
        ("rigid_body", {"observe_hover_thrust": True, "params": "crazyflie", "mass_range_kg": None}),
        ("rigid_body", {"observe_yaw_error": True, "observe_hover_thrust": True, "mass_range_kg": None}),
    ],
)
def test_the_c_observation_builder_gives_the_envs_observation_on_every_model(
    model: str, extra: dict[str, Any], tmp_path: Path
) -> None:
    """Random states of each model (random actions from spread starts): the builder, fed the state as a flight
    controller holds it (position, velocity, attitude quaternion, body rates), the reference, the look-ahead
    points and the last actions, gives the env's observation: relative error at most 1e-6 of max(|value|, 1)."""
    options = {
        "model": model,
        "action_history": 3,
        "lookahead_steps": 4,
        "start_attitude_spread_rad": 0.4,
        "start_velocity_spread_mps": 1.0,
        "start_position_spread_m": 1.0,
        **extra,
    }
    env = gym.make("quadgym/Track-v0", **options)
    base: Any = env.unwrapped
    builder = Builder(random_actor("quadgym/Track-v0", options), tmp_path)
    rng = np.random.default_rng(1)
    worst, compared = 0.0, 0
    for episode in range(8):
        obs, _ = env.reset(seed=100 + episode)
        history = np.zeros((builder.k, builder.a))
        for _ in range(60):
            hover = float(obs[-1]) if extra.get("observe_hover_thrust") else 0.0
            built, code = builder.observe(
                base.state, base.reference, base._internal.lookahead_positions, history, hover
            )
            assert code == 0
            worst = max(worst, float(np.max(np.abs(built - obs) / np.maximum(np.abs(obs), 1.0))))
            compared += 1
            action = rng.uniform(-1, 1, builder.a).astype(np.float32)
            history = np.roll(history, 1, axis=0)
            history[0] = action
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
    env.close()
    assert compared >= 100
    assert worst <= 1e-6, f"{model}: worst relative error {worst:.2e} over {compared} states"
    if model == "rigid_body":
        # The vehicle as designed (no mass draw here): the header's constant is the env's observed value.
        assert builder.hover == pytest.approx(float(obs[-1]), rel=1e-7)


def test_the_builder_flags_a_non_finite_input_and_keeps_the_envs_nan_rule(tmp_path: Path) -> None:
    builder = Builder(random_actor("quadgym/Track-v0", {}), tmp_path)
    state = np.zeros(12)
    state[2] = np.nan
    out, code = builder.observe(state, np.zeros(12), np.zeros((builder.h, 3)), np.zeros((builder.k, builder.a)), 0.0)
    assert code == 1
    assert out[2] == 0.0  # the env's clip turns a NaN error into 0


def crazyflie_app(tmp_path: Path, actor: export.Actor) -> tuple[dict[str, Path], crazyflie.FirmwareController]:
    written = crazyflie.write_app(actor, tmp_path / "app", "qg")
    lib = crazyflie.build_host_library(tmp_path / "app", firmware(), name="qg")
    return written, crazyflie.FirmwareController(lib, "qg")


def test_the_app_has_the_firmwares_layout_and_the_controller_includes_only_its_interface_headers(
    tmp_path: Path,
) -> None:
    written, _ = crazyflie_app(tmp_path, random_actor("quadgym/Crazyflie-v0", {}))
    root = tmp_path / "app"
    assert (root / "Kbuild").read_text() == "obj-y += src/\n"
    assert "CONFIG_CONTROLLER_OOT=y" in (root / "app-config").read_text()
    assert "tools/make/oot.mk" in (root / "Makefile").read_text()
    assert set((root / "src" / "Kbuild").read_text().split()) >= {"qg_controller.o", "qg.o", "qg_app.o"}
    controller = written["controller"].read_text()
    includes = [line for line in controller.splitlines() if line.startswith("#include")]
    assert includes == ['#include "controller.h"', '#include "stabilizer_types.h"', '#include "qg.h"']
    assert "void controllerOutOfTree(control_t *control, const setpoint_t *setpoint" in controller
    assert "controlModeForce" in controller
    app = written["app"].read_text()
    assert '#include "FreeRTOS.h"' in app and "void appMain(void)" in app
    assert "FreeRTOS" not in controller


def hover_row() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    state = np.zeros(12)
    state[2] = 1.0
    reference = np.zeros(12)
    reference[2] = 1.0
    return state, state, reference


def test_the_controller_holds_the_hover_split_over_the_x_layout_and_fails_safe(tmp_path: Path) -> None:
    """At hover with a zero action in body_rates mode the four motors get the same force, m g / 4 of the full
    thrust (a0 = 0 is m g); a NaN state sets the failsafe: every motor off, latched until init."""
    options = {"action_mode": "body_rates"}
    actor = random_actor("quadgym/Crazyflie-v0", options)
    zero = tuple(export.Layer(layer.weight * 0, layer.bias * 0, layer.activation) for layer in actor.layers)
    actor = export.Actor(**{**actor.__dict__, "layers": zero})
    _, controller = crazyflie_app(tmp_path, actor)
    state, true_state, reference = hover_row()
    forces = controller.tick(state, true_state, reference, 0)
    hover = _core.EnvSpec("crazyflie", {}).deployment_c("x")[0]
    fraction = float(next(line.split()[2] for line in hover.splitlines() if "HOVER_THRUST_FRACTION" in line))
    np.testing.assert_allclose(forces, fraction, rtol=1e-6)
    assert not controller.failsafe
    state = state.copy()
    state[0] = np.nan
    forces = controller.tick(state, true_state, reference, 10)
    assert controller.failsafe and np.all(forces == crazyflie.SAFE_FORCE)
    forces = controller.tick(*hover_row(), 20)
    assert controller.failsafe and np.all(forces == crazyflie.SAFE_FORCE)
    controller.reset()
    assert not controller.failsafe


def test_a_roll_rate_demand_raises_the_left_motors_as_the_firmwares_power_distribution(tmp_path: Path) -> None:
    """A positive roll-rate action (about body +x) speeds up M3 and M4 (rear-left, front-left), as the firmware's
    force-torque distribution does for a positive roll torque."""
    actor = random_actor("quadgym/Crazyflie-v0", {})
    n = actor.observation_size
    layers = (export.Layer(np.zeros((4, n), np.float32), np.array([0, 0.5, 0, 0], np.float32), "identity"),)
    actor = export.Actor(**{**actor.__dict__, "layers": layers})
    _, controller = crazyflie_app(tmp_path, actor)
    forces = controller.tick(*hover_row(), 0)
    assert forces[2] > forces[0] and forces[3] > forces[1]
    assert forces[2] == pytest.approx(forces[3]) and forces[0] == pytest.approx(forces[1])


def test_the_harness_flies_the_controller_as_the_env_flies_the_policy(tmp_path: Path) -> None:
    """Noise and delays off, the same random-weight policy flown two ways: in Python (the env's body_rates mode,
    its rate loop every physics step) and through the generated firmware controller at 1 kHz (the rate loop in
    C, motor forces into the env): the same trajectory to within float32 rounding of the firmware's structs."""
    options = {
        "observation_delay_steps": 0,
        "sensor": {},
        "wind": "none",
        "dryden": None,
        "episode_secs": 1.0,
        "lookahead_steps": 0,
    }
    actor = random_actor("quadgym/Crazyflie-v0", options, seed=3)
    zeroed = list(actor.layers)
    zeroed[-1] = export.Layer(zeroed[-1].weight * 0.05, zeroed[-1].bias * 0, "identity")
    actor = export.Actor(**{**actor.__dict__, "layers": tuple(zeroed)})
    _, controller = crazyflie_app(tmp_path, actor)
    h, c = export.write_c(actor, tmp_path / "py", "qgpy")
    del h, c
    ort = pytest.importorskip("onnxruntime", reason="the Python flight runs the ONNX policy: needs quadgym[export]")
    onnx_path = export.write_onnx(actor, tmp_path / "p.onnx")
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])

    def policy(obs: np.ndarray) -> np.ndarray:
        return session.run(None, {"observation": obs[None].astype(np.float32)})[0][0]

    env = gym.make("quadgym/Crazyflie-v0", **options)
    base: Any = env.unwrapped
    obs, _ = env.reset(seed=5)
    python_path = [base.state[:3].copy()]
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        python_path.append(base.state[:3].copy())
        done = terminated or truncated
    env.close()
    flown = crazyflie.fly(controller, actor, [5])
    firmware_path = flown[0].states[:: crazyflie.policy_ticks(actor.control_dt_secs), :3]
    m = min(len(python_path), len(firmware_path))
    assert m >= 50
    gap = float(np.max(np.linalg.norm(np.asarray(python_path[:m]) - firmware_path[:m], axis=1)))
    assert gap < 1e-3, f"the firmware flight leaves the Python flight by {gap:.2e} m"


def test_the_cortex_m4f_build_of_the_controller_has_a_size(tmp_path: Path) -> None:
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc is not installed (make test installs Debian's gcc-arm-none-eabi where it can)")
    actor = random_actor("quadgym/Crazyflie-v0", {}, width=64)
    crazyflie.write_app(actor, tmp_path / "app", "qg")
    size = crazyflie.mcu_controller_footprint(tmp_path / "app", firmware(), name="qg")
    weights = export.footprint(actor)["weights"]
    assert weights < size["flash"] < weights + 64_000
    assert 2 * 64 * 4 <= size["ram"] < 4_096
    assert 0 < size["stack"] < 1_800  # the stabilizer task's whole stack (3 * 150 words)


def test_the_app_file_compiles_with_the_firmwares_headers_and_stub_freertos(tmp_path: Path) -> None:
    """appMain's file needs FreeRTOS and the firmware build's generated autoconf.h, which the pinned headers lack:
    with stubs standing in for those three it compiles against the firmware's own app.h, debug.h and log.h."""
    written = crazyflie.write_app(random_actor("quadgym/Crazyflie-v0", {}), tmp_path / "app", "qg")
    stubs = tmp_path / "stubs"
    stubs.mkdir()
    (stubs / "FreeRTOS.h").write_text("#include <stdint.h>\ntypedef uint32_t TickType_t;\n")
    (stubs / "task.h").write_text("void vTaskDelay(TickType_t);\n#define M2T(ms) ((TickType_t)(ms))\n")
    (stubs / "autoconf.h").write_text("/* the firmware build generates this from its Kconfig */\n")
    flags = [*crazyflie.FIRMWARE_CFLAGS, "-fsyntax-only", f"-I{stubs}", f"-I{tmp_path / 'app' / 'src'}"]
    flags += [f"-I{firmware() / d}" for d in crazyflie.FIRMWARE_INCLUDE_DIRS]
    done = subprocess.run([cc(), *flags, str(written["app"])], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_bad_requests_name_their_cause(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match=r"outputs motor forces .* 'thrust_accel'"):
        crazyflie.write_app(random_actor("quadgym/Track-v0", {}), tmp_path / "a")
    with pytest.raises(ConfigError, match="vehicle_blend draws the designed vehicle"):
        crazyflie.write_app(random_actor("quadgym/Robust-v0", {"action_mode": "body_rates"}), tmp_path / "b")
    with pytest.raises(ConfigError, match="yaw_last"):
        crazyflie.write_app(
            random_actor("quadgym/Crazyflie-v0", {"params": {"mixer": "yaw_last", "rotor_layout": "cross"}}),
            tmp_path / "c",
        )
    with pytest.raises(ConfigError, match="not a whole number of the firmware's 1 ms ticks"):
        crazyflie.policy_ticks(0.0125)
    monkeypatch.setenv(crazyflie.FIRMWARE_ENV_VAR, str(tmp_path / "nowhere"))
    with pytest.raises(ConfigError, match=r"\$CRAZYFLIE_FIRMWARE .*nowhere.* the fallback \(not set\)"):
        crazyflie.firmware_dir(None)
    monkeypatch.delenv(crazyflie.FIRMWARE_ENV_VAR)
    with pytest.raises(ConfigError, match="unknown target 'esp32'"):
        raise_from_cli(["x.pt", "--out", str(tmp_path), "--target", "esp32"])
    assert os.environ.get(crazyflie.FIRMWARE_ENV_VAR) is None


def raise_from_cli(argv: list[str]) -> None:
    """Runs ``quadgym-export`` and raises its printed error as a ConfigError."""
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = export.main(argv)
    if code != 0:
        raise ConfigError(err.getvalue())


#: How far the firmware flights' mean RMSE may be from the direct flights', per axis, over the same held-out
#: references (per episode they differ more: the noise draws and the look-ahead differ, see docs/crazyflie.md).
CLOSED_LOOP_RMSE_TOLERANCE_M = 0.03


@pytest.fixture(scope="module")
def trained_crazyflie(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A policy of the fast backend on Crazyflie-v0 (10⁶ env steps, seed 0: about a minute here)."""
    pytest.importorskip("skrl", reason="trains with the fast backend: needs quadgym[fast]")
    from quadgym.train.fast import train_ppo

    return train_ppo("quadgym/Crazyflie-v0", 1_000_000, 256, 0, checkpoint=tmp_path_factory.mktemp("cf") / "p.pt")


def test_the_exported_controller_flies_the_heldout_references_as_the_policy_does(
    trained_crazyflie: Any, tmp_path: Path
) -> None:
    """With every delay and noise of Crazyflie-v0 on: the trained policy flown directly in Python and its
    exported firmware controller flown by the 1 kHz harness finish the same held-out references, and their mean
    RMSE per axis differ by at most CLOSED_LOOP_RMSE_TOLERANCE_M."""
    from quadgym.train.compare import HELDOUT_SEED, _episode, rollout

    seeds = [HELDOUT_SEED + k for k in range(5)]
    env = gym.make("quadgym/Crazyflie-v0")
    direct = [
        _episode("ppo", "heldout", s, rollout(env, lambda o: trained_crazyflie.predict(o[None])[0][0], s)).metrics
        for s in seeds
    ]
    env.close()
    actor = export.load_actor(trained_crazyflie.checkpoint)
    crazyflie.write_app(actor, tmp_path / "app")
    controller = crazyflie.FirmwareController(crazyflie.build_host_library(tmp_path / "app", firmware()))
    flown = [f.episode.metrics for f in crazyflie.fly(controller, actor, seeds)]
    assert sum(m["success"] for m in direct) >= 4, direct
    for seed, d, f in zip(seeds, direct, flown, strict=True):
        assert f["success"] == d["success"], (seed, d, f)
    both = [k for k, d in enumerate(direct) if d["success"]]
    for axis in "xyz":
        key = f"rmse_{axis}_m"
        gap = abs(np.mean([flown[k][key] for k in both]) - np.mean([direct[k][key] for k in both]))
        assert gap <= CLOSED_LOOP_RMSE_TOLERANCE_M, (
            axis,
            gap,
            [direct[k][key] for k in both],
            [flown[k][key] for k in both],
        )


def test_the_command_writes_the_app_and_says_its_size(
    trained_crazyflie: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv(crazyflie.FIRMWARE_ENV_VAR, str(firmware()))
    monkeypatch.chdir(tmp_path)  # a relative --out, as a user types it
    args = [str(trained_crazyflie.checkpoint), "--target", "crazyflie", "--out", "app"]
    if shutil.which("arm-none-eabi-gcc"):
        args.append("--mcu-size")
    assert export.main(args) == 0
    out = capsys.readouterr().out
    assert "quadgym_policy_controller.c (controller)" in out
    assert (tmp_path / "app" / "app-config").is_file()
    if "--mcu-size" in args:
        assert "Cortex-M4F controller and policy" in out and "stack at most" in out
