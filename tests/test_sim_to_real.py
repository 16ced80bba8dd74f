"""The sim-to-real options from Python: the drawn delays in the reset info (scalar and batch), the sensor model
and the action history in the observation space, gymnasium's checker, and named errors. Exactness and statistics
are tested in Rust (`env-core/tests/delays.rs`, `env-core/tests/sensor.rs`)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from gymnasium.utils.env_checker import check_env


def test_the_drawn_delays_are_in_the_reset_info() -> None:
    env = gym.make("quadgym/Track-v0", action_delay_steps=2, observation_delay_steps=[0, 3])
    seen = set()
    for seed in range(12):
        _, info = env.reset(seed=seed)
        assert info["action_delay_steps"] == 2
        assert 0 <= info["observation_delay_steps"] <= 3
        seen.add(info["observation_delay_steps"])
    assert len(seen) > 1, "the observation delay is drawn per episode"
    _, again = env.reset(seed=5)
    _, first = env.reset(seed=5)
    assert again["observation_delay_steps"] == first["observation_delay_steps"], "reproducible per seed"
    _, plain = gym.make("quadgym/Track-v0").reset(seed=0)
    assert "action_delay_steps" not in plain, "envs without delays keep their info"


def test_a_delayed_env_passes_gymnasiums_checker() -> None:
    check_env(gym.make("quadgym/Hover-v0", action_delay_steps=[1, 3], observation_delay_steps=2).unwrapped)


def test_the_batch_reports_every_envs_delays() -> None:
    envs = gym.make_vec("quadgym/Hover-v0", num_envs=16, action_delay_steps=[0, 3], observation_delay_steps=[0, 3])
    _, info = envs.reset(seed=1)
    for key in ("action_delay_steps", "observation_delay_steps"):
        assert info[key].shape == (16,) and info[f"_{key}"].all()
        assert info[key].max() <= 3 and len(set(info[key].tolist())) > 1
    for i in (0, 7):
        _, single = gym.make("quadgym/Hover-v0", action_delay_steps=[0, 3], observation_delay_steps=[0, 3]).reset(
            seed=1 + i
        )
        assert single["action_delay_steps"] == info["action_delay_steps"][i]
        assert single["observation_delay_steps"] == info["observation_delay_steps"][i]
    envs.close()


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"action_delay_steps": -1}, "action_delay_steps"),
        ({"action_delay_steps": 1.5}, "action_delay_steps"),
        ({"observation_delay_steps": [3, 1]}, "observation_delay_steps"),
        ({"observation_delay_steps": 1000}, "observation_delay_steps"),
        ({"action_delay_steps": "two"}, "action_delay_steps"),
    ],
)
def test_bad_delays_are_config_errors_naming_the_key(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(quadgym.ConfigError, match=key):
        gym.make("quadgym/Hover-v0", **kwargs)


SENSOR = {
    "position_noise_std_m": 0.01,
    "velocity_noise_std_mps": 0.02,
    "attitude_noise_std_rad": 0.005,
    "rate_noise_std_radps": 0.01,
    "position_bias_std_m": 0.02,
    "attitude_bias_std_rad": 0.01,
    "rate_bias_std_radps": 0.005,
    "rate_bias_walk_radps_per_sqrt_s": 0.01,
}


def test_a_noisy_delayed_env_with_an_action_history_passes_the_checkers() -> None:
    env = gym.make(
        "quadgym/Track-v0", sensor=SENSOR, action_history=4, action_delay_steps=[0, 2], observation_delay_steps=1
    )
    plain = gym.make("quadgym/Track-v0")
    assert env.observation_space.shape[0] == plain.observation_space.shape[0] + 3 * 4
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)


def test_the_sensor_noise_changes_the_observation_not_the_flight() -> None:
    noisy = gym.make("quadgym/Hover-v0", sensor={"position_noise_std_m": 0.05})
    clean = gym.make("quadgym/Hover-v0")
    a, _ = noisy.reset(seed=3)
    b, _ = clean.reset(seed=3)
    assert not np.array_equal(a[:3], b[:3]) and np.array_equal(a[3:15], b[3:15])
    for _ in range(20):
        noisy.step(np.zeros(4, dtype=np.float32))
        clean.step(np.zeros(4, dtype=np.float32))
    np.testing.assert_array_equal(noisy.unwrapped.state, clean.unwrapped.state)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"sensor": {"position_noise_std_m": -1.0}}, "sensor.position_noise_std_m"),
        ({"sensor": {"gyro": 0.1}}, "gyro"),
        ({"sensor": {"rate_noise_std_radps": float("nan")}}, "sensor.rate_noise_std_radps"),
        ({"action_history": 0}, "action_history"),
    ],
)
def test_bad_sensor_options_are_config_errors_naming_the_key(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(quadgym.ConfigError, match=key.replace(".", r"\.")):
        gym.make("quadgym/Hover-v0", **kwargs)


ACTUATORS = {
    "model": "full",
    "action_mode": "rotor_speeds",
    "motor_time_constant_range_secs": [0.01, 0.04],
    "inertia_scale_range": [0.8, 1.2],
    "arm_length_scale_range": [0.9, 1.1],
    "thrust_factor_scale_range": [0.9, 1.1],
    "torque_factor_scale_range": [0.8, 1.2],
    "max_rotor_speed_scale_range": [0.9, 1.0],
}


def test_actuator_randomisation_runs_in_the_scalar_env_and_the_batch() -> None:
    env = gym.make("quadgym/Hover-v0", **ACTUATORS)
    check_env(env.unwrapped)
    envs = gym.make_vec("quadgym/Hover-v0", num_envs=8, **ACTUATORS)
    obs, _ = envs.reset(seed=2)
    single, _ = gym.make("quadgym/Hover-v0", **ACTUATORS).reset(seed=2 + 5)
    np.testing.assert_array_equal(obs[5], single)
    for _ in range(30):
        obs, *_ = envs.step(np.zeros((8, 4), dtype=np.float32))
    assert np.isfinite(obs).all()
    envs.close()


def test_actuator_ranges_on_the_reduced_model_are_config_errors() -> None:
    with pytest.raises(quadgym.ConfigError, match=r"inertia_scale_range.*reduced model"):
        gym.make("quadgym/Hover-v0", inertia_scale_range=[0.8, 1.2])
    with pytest.raises(quadgym.ConfigError, match="thrust_factor_scale_range"):
        gym.make("quadgym/Hover-v0", model="full", thrust_factor_scale_range=[1.2, 0.8])


def test_the_rigid_body_model_is_an_option_of_every_env() -> None:
    env = gym.make("quadgym/Hover-v0", model="rigid_body", action_mode="rotor_speeds")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, _, terminated, _, _ = env.step(np.zeros(4, dtype=np.float32))
        assert not terminated
    assert np.isfinite(obs).all()
    expert = gym.make("quadgym/Track-v0", model="rigid_body", action_mode="residual")
    expert.reset(seed=1)
    expert.step(expert.unwrapped.expert_action("af-pd-smc"))


def test_robust_v0_passes_gymnasiums_checker_and_observes_its_vehicle() -> None:
    env = gym.make("quadgym/Robust-v0")
    check_env(env.unwrapped, skip_render_check=True)
    # 15 state + 3 look-ahead points + 4 past actions of 4 + the hover thrust fraction.
    assert env.observation_space.shape == (41,) and env.action_space.shape == (4,)
    assert env.observation_space.low[-1] == 0.0 and env.observation_space.high[-1] == 1.0
    fractions, masses = set(), set()
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        assert 0 <= info["action_delay_steps"] <= 3 and 0 <= info["observation_delay_steps"] <= 3
        assert 0.027 <= info["plant_mass_kg"] <= 1.5
        assert 0.0 < obs[-1] <= 1.0
        fractions.add(float(obs[-1]))
        masses.add(info["plant_mass_kg"])
    assert len(fractions) == 8 and len(masses) == 8, "each episode flies another vehicle"
    # The option turns it off, and every preset value can be overridden.
    plain = gym.make("quadgym/Robust-v0", observe_hover_thrust=False, action_history=1)
    assert plain.observation_space.shape == (28,)


def test_robust_v0_runs_as_a_native_batch() -> None:
    venv = gym.make_vec("quadgym/Robust-v0", num_envs=6, vectorization_mode="vector_entry_point")
    obs, info = venv.reset(seed=3)
    assert obs.shape == (6, 41) and len(set(info["plant_mass_kg"].tolist())) == 6
    scalar = gym.make("quadgym/Robust-v0")
    s_obs, _ = scalar.reset(seed=5)
    np.testing.assert_array_equal(obs[2], s_obs)
    for _ in range(20):
        obs, *_ = venv.step(np.zeros((6, 4), dtype=np.float32))
    assert np.isfinite(obs).all()
    venv.close()


def test_the_experts_fly_robust_v0_without_delays_and_lag() -> None:
    # What the experts need: with the delays and the motor lag off, AF-PD-SMC flies every drawn vehicle for the
    # whole episode (Crazyflie to 1.5 kg, perturbed, with sensor noise and wind). With them on it loses most of
    # them (the README's Robust-v0 table): the paper's gains leave no margin for 30-60 ms of delay.
    env = gym.make(
        "quadgym/Robust-v0", action_delay_steps=0, observation_delay_steps=0, motor_time_constant_range_secs=None
    )
    base = env.unwrapped
    for seed in range(4):
        env.reset(seed=200 + seed)
        steps = 0
        while True:
            _, _, terminated, truncated, info = env.step(base.expert_action("af-pd-smc"))
            steps += 1
            if terminated or truncated:
                break
        assert truncated and not terminated, f"seed {200 + seed}: {info.get('termination_reason')} at step {steps}"


@pytest.mark.parametrize(
    "kwargs,key",
    [
        ({"vehicle_blend": {"toward": "paper", "fraction_range": [0.7, 0.1]}}, "vehicle_blend.fraction_range"),
        ({"vehicle_blend": {"toward": "paper", "fraction_range": [0.0, float("nan")]}}, "vehicle_blend"),
        ({"vehicle_blend": {"toward": "no-such-vehicle", "fraction_range": [0, 1]}}, "vehicle_blend.toward"),
        ({"vehicle_blend": {"toward": {"inertia_kg_m2": [-1, 1, 1]}, "fraction_range": [0, 1]}}, "vehicle_blend"),
        ({"mass_range_kg": [0.1, 0.2]}, "mass_range_kg"),
        ({"params": "crazyfly"}, "params"),
        ({"action_delay_steps": [0, 2000]}, "action_delay_steps"),
    ],
)
def test_bad_robust_options_are_config_errors_naming_the_key(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(quadgym.ConfigError, match=key.replace(".", r"\.")):
        gym.make("quadgym/Robust-v0", **kwargs)


def test_the_crazyflie_preset_is_an_option_of_every_env() -> None:
    env = gym.make("quadgym/Hover-v0", model="rigid_body", params="crazyflie", action_mode="rotor_speeds")
    _, info = env.reset(seed=0)
    assert info["plant_mass_kg"] == pytest.approx(0.027)
    obs, *_ = env.step(np.zeros(4, dtype=np.float32))
    assert np.isfinite(obs).all()


def _crazyflie(action_mode: str, **kwargs: object) -> gym.Env:
    """The Crazyflie on the rigid body in ``action_mode``, starting at rest on its reference."""
    return gym.make(
        "quadgym/Hover-v0",
        model="rigid_body",
        params="crazyflie",
        action_mode=action_mode,
        start_position_spread_m=0.0,
        start_velocity_spread_mps=0.0,
        start_attitude_spread_rad=0.0,
        **kwargs,
    )


def test_the_crazyflie_flies_its_firmwares_x_layout() -> None:
    # M1 front-right, M2 rear-right, M3 rear-left, M4 front-left: the left pair faster rolls it to the right (−y),
    # the rear pair faster pitches the nose down and it moves forward (+x).
    def drift(action: list[float]) -> np.ndarray:
        env = _crazyflie("rotor_speeds", episode_secs=1.0)
        env.reset(seed=0)
        start = env.unwrapped.state[:3].copy()
        for _ in range(20):
            env.step(np.array(action, dtype=np.float32))
        moved = env.unwrapped.state[:3] - start
        env.close()
        return moved

    assert quadgym._core.EnvSpec("custom", {"params": "crazyflie"}).options()["params"] == "crazyflie"
    roll = drift([-0.05, -0.05, 0.05, 0.05])
    pitch = drift([-0.05, 0.05, 0.05, -0.05])
    assert roll[1] < -1e-3 and abs(roll[0]) < 0.2 * abs(roll[1]), roll
    assert pitch[0] > 1e-3 and abs(pitch[1]) < 0.2 * abs(pitch[0]), pitch


def test_a_blend_across_rotor_layouts_is_a_config_error_naming_the_key() -> None:
    with pytest.raises(quadgym.ConfigError, match=r"vehicle_blend\.toward\.rotor_layout.*only vehicles of one rotor"):
        gym.make("quadgym/Robust-v0", vehicle_blend={"toward": "paper", "fraction_range": [0.0, 1.0]})
    env = gym.make("quadgym/Robust-v0", vehicle_blend={"toward": {"rotor_layout": "cross"}, "fraction_range": [0, 1]})
    env.close()


def test_motor_forces_are_the_firmwares_normalised_thrusts() -> None:
    # f_i = (1 + a_i) / 2 of the rotor's full thrust: at the hover fraction on every motor the vehicle holds still.
    env = _crazyflie("motor_forces", observe_hover_thrust=True, episode_secs=4.0)
    obs, _ = env.reset(seed=0)
    hover_fraction = float(obs[-1])
    assert 0.4 < hover_fraction < 0.5  # the Crazyflie's thrust-to-weight ratio is 2.24
    start = env.unwrapped.state[:3].copy()
    for _ in range(100):
        obs, _, terminated, _, _ = env.step(np.full(4, 2 * hover_fraction - 1, dtype=np.float32))
        assert not terminated
    assert np.abs(env.unwrapped.state[:3] - start).max() < 1e-6
    # More on every motor climbs; the expert's motor_forces actions fly the hover.
    env.step(np.full(4, 2 * hover_fraction - 0.9, dtype=np.float32))
    assert env.unwrapped.state[8] > 0
    env.reset(seed=1)
    for _ in range(300):
        obs, _, terminated, _, _ = env.step(env.unwrapped.expert_action("pid"))
        assert not terminated
    assert np.abs(obs[:3]).max() < 0.05  # the position error


def test_motor_forces_need_a_model_with_rotors() -> None:
    with pytest.raises(quadgym.ConfigError, match="invalid action_mode='motor_forces' with model='reduced'"):
        gym.make("quadgym/Hover-v0", action_mode="motor_forces")


def test_the_mixer_is_a_parameter_of_the_vehicle() -> None:
    spec = quadgym._core.EnvSpec("custom", {"model": "rigid_body", "params": {"mixer": "yaw_last"}})
    assert spec.options()["params"]["mixer"] == "yaw_last"
    env = gym.make("quadgym/Hover-v0", model="rigid_body", params={"mixer": "yaw_last"})
    env.reset(seed=0)
    obs, *_ = env.step(np.zeros(4, dtype=np.float32))
    assert np.isfinite(obs).all()
    env.close()
    with pytest.raises(
        quadgym.ConfigError, match=r"invalid params\.mixer: unknown variant `airmode`, expected `direct` or `yaw_last`"
    ):
        gym.make("quadgym/Hover-v0", model="rigid_body", params={"mixer": "airmode"})


def test_a_body_rate_step_is_tracked_by_the_firmwares_rate_loop() -> None:
    # 3 rad/s about body x from rest, the loop and the policy at 1 kHz: the 10-90 % rise and the overshoot of
    # docs/sim-to-real.md, without and with a 20 ms motor lag.
    for lag_secs, (rise_lo, rise_hi) in ((0.0, (0.030, 0.050)), (0.02, (0.015, 0.035))):
        env = _crazyflie("body_rates", physics_dt_secs=0.001, control_decimation=1, motor_time_constant_secs=lag_secs)
        env.reset(seed=0)
        rates = []
        for _ in range(300):
            env.step(np.array([0.0, 0.5, 0.0, 0.0], dtype=np.float32))
            rates.append(-env.unwrapped.state[10])  # ω_x = −φ̇
        env.close()
        w = np.array(rates) / 3.0
        rise = (np.argmax(w >= 0.9) - np.argmax(w >= 0.1)) * 0.001
        assert rise_lo <= rise <= rise_hi, rise
        assert 1.0 < w.max() < 1.1 and abs(w[-1] - 1.0) < 0.05, (w.max(), w[-1])


@pytest.mark.parametrize("expert", ["pid", "af-pd-smc"])
def test_the_experts_drive_body_rates_mode(expert: str) -> None:
    env = _crazyflie("body_rates", episode_secs=5.0, reference="circle")
    obs, _ = env.reset(seed=1)
    errors = []
    for _ in range(500):
        obs, _, terminated, _, _ = env.step(env.unwrapped.expert_action(expert))
        assert not terminated
        errors.append(float(np.linalg.norm(obs[:3])))
    assert max(errors[100:]) < 0.05, max(errors[100:])


def test_body_rates_need_a_model_with_rotors() -> None:
    with pytest.raises(quadgym.ConfigError, match="invalid action_mode='body_rates' with model='reduced'"):
        gym.make("quadgym/Hover-v0", action_mode="body_rates")
