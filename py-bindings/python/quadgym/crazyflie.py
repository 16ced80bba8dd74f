"""The Crazyflie firmware target of ``quadgym-export``, and the harness that flies the exported controller in quadgym.

``quadgym-export CHECKPOINT --target crazyflie --out DIR`` (or :func:`write_app`) writes an out-of-tree app for
the Crazyflie 2.x firmware's app layer, laid out as the firmware's ``examples/app_out_of_tree_controller``:

- ``src/<name>_controller.c``: ``controllerOutOfTreeInit``, ``controllerOutOfTreeTest`` and
  ``controllerOutOfTree`` as ``controller.h`` declares them. It includes only the firmware's interface headers
  (``controller.h``, ``stabilizer_types.h`` and what they include) and the policy's header;
- ``src/<name>.h``, ``src/<name>.c``: the policy (:func:`quadgym.export.write_c`, buffers in static RAM), the
  observation builder and the action map to normalised motor forces, the last two written by Rust from the
  env's own definitions;
- ``src/<name>_app.c``: ``appMain`` with the FreeRTOS includes (only the firmware build needs them) and a log
  group with the controller's failsafe flag;
- ``Makefile``, ``Kbuild``, ``src/Kbuild`` and ``app-config``, as the firmware's example has them.

Every tick of the firmware's 1 kHz loop (``RATE_MAIN_LOOP``) the controller maps ``state_t``, ``setpoint_t`` and
the gyro of ``sensorData_t`` to the plain state of the observation builder, runs the policy every
:data:`MAIN_LOOP_HZ` × control period ticks (holding its last action in between), turns the action into motor
forces (``body_rates``: quadgym's rate loop and the ``×`` mixer, every tick; ``motor_forces``: the fractions
themselves) and outputs ``controlModeForce``. The frames: the firmware's world and body frames are quadgym's
(x forward, y left, z up); its quaternion ``(x, y, z, w)`` is world ← body like quadgym's; the gyro's °/s become
rad/s. The look-ahead points the observation may hold come from the setpoint's position, velocity and
acceleration, ``r + v t + a t² / 2`` (the firmware's setpoint carries no trajectory).

:func:`build_host_library` compiles the same sources with the host's C compiler against the firmware's headers
into a shared library, and :func:`fly` drives it at 1 kHz from a quadgym env in ``motor_forces`` mode
(:func:`harness_options`): quadgym's state → ``state_t``, ``controllerOutOfTree`` → ``control_t`` → the env.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadgym.errors import ConfigError

__all__ = [
    "FIRMWARE_ENV_VAR",
    "FIRMWARE_INCLUDE_DIRS",
    "MAIN_LOOP_HZ",
    "SAFE_FORCE",
    "FirmwareController",
    "Flight",
    "build_host_library",
    "firmware_dir",
    "fly",
    "harness_options",
    "mcu_controller_footprint",
    "policy_ticks",
    "write_app",
]

#: The environment variable naming a checkout of bitcraze/crazyflie-firmware (its headers are read from there).
FIRMWARE_ENV_VAR = "CRAZYFLIE_FIRMWARE"
#: The firmware's folders of interface headers that ``controller.h`` and ``stabilizer_types.h`` need.
FIRMWARE_INCLUDE_DIRS = (
    "src/modules/interface",
    "src/modules/interface/controller",
    "src/hal/interface",
    "src/utils/interface",
    "src/utils/interface/lighthouse",
    "src/config",
    "src/platform/interface",
    "src/drivers/interface",
)
#: The firmware's main loop, Hz (``RATE_MAIN_LOOP`` in ``stabilizer_types.h``): the controller's call rate.
MAIN_LOOP_HZ = 1000
#: The normalised force of every motor while the failsafe holds: the motors off.
SAFE_FORCE = 0.0
#: The action modes the controller can output as ``controlModeForce``.
DEPLOYABLE_MODES = ("motor_forces", "body_rates")


def firmware_dir(fallback: str | Path | None = None) -> Path:
    """The firmware checkout to compile against: ``$CRAZYFLIE_FIRMWARE`` if set, else ``fallback``; a
    ConfigError naming both when neither holds ``src/modules/interface/controller/controller.h``."""
    tried = []
    for label, place in ((f"${FIRMWARE_ENV_VAR}", os.environ.get(FIRMWARE_ENV_VAR)), ("the fallback", fallback)):
        if place:
            path = Path(place).expanduser().resolve()
            if (path / "src/modules/interface/controller/controller.h").is_file():
                return path
            tried.append(f"{label} {str(path)!r} (no src/modules/interface/controller/controller.h)")
        else:
            tried.append(f"{label} (not set)")
    raise ConfigError(
        "no Crazyflie firmware headers: set " + FIRMWARE_ENV_VAR + " to a checkout of bitcraze/crazyflie-firmware; "
        "tried " + ", ".join(tried)
    )


def _includes(firmware: Path) -> list[str]:
    return [f"-I{firmware / d}" for d in FIRMWARE_INCLUDE_DIRS]


def policy_ticks(control_dt_secs: float) -> int:
    """Ticks of the firmware's 1 kHz loop per policy step; a ConfigError unless the control period is a whole
    number of milliseconds."""
    ticks = round(control_dt_secs * MAIN_LOOP_HZ)
    if ticks < 1 or abs(ticks - control_dt_secs * MAIN_LOOP_HZ) > 1e-9:
        raise ConfigError(
            f"the policy's control period {control_dt_secs} s is not a whole number of the firmware's "
            f"{1000 / MAIN_LOOP_HZ:g} ms ticks"
        )
    return ticks


def _c(v: float) -> str:
    """A C double literal of ``v`` (``repr`` is Python's shortest round-trip form)."""
    text = repr(float(v))
    return text if any(c in text for c in ".e") else text + ".0"


def write_app(actor: Any, folder: str | Path, name: str = "quadgym_policy") -> dict[str, Path]:
    """Writes the out-of-tree app of ``actor`` (a :class:`quadgym.export.Actor` in ``motor_forces`` or
    ``body_rates`` mode) into ``folder``; returns the paths by kind (``controller``, ``app``, ``h``, ``c``,
    ``makefile``, ``kbuild``, ``src_kbuild``, ``app_config``). A ConfigError for another action mode, a control
    period that is no whole number of ticks, or an env whose action map has no C form (named by Rust)."""
    from quadgym import export

    if actor.action_mode not in DEPLOYABLE_MODES:
        raise ConfigError(
            f"the Crazyflie target outputs motor forces (controlModeForce): the policy's action_mode is "
            f"{actor.action_mode!r}; train one in {' or '.join(map(repr, DEPLOYABLE_MODES))}"
        )
    ticks = policy_ticks(actor.control_dt_secs)
    export._c_name(name)
    spec = actor.spec()
    options = spec.options()
    root = Path(folder)
    src = root / "src"
    h, c = export.write_c(actor, src, name, static_buffers=True)
    upper = name.upper()
    controller = f"""/* Generated by quadgym (quadgym-export --target crazyflie) from a {actor.source} checkpoint of
 * {actor.env_id}, action_mode={actor.action_mode}. Do not edit: export again instead.
 *
 * The Crazyflie firmware's out-of-tree controller (CONFIG_CONTROLLER_OOT). Every tick of the 1 kHz stabilizer
 * loop: state_t, setpoint_t and the gyro -> the policy's observation (every {upper}_TICKS_PER_STEP ticks, the
 * action held in between) -> normalised motor forces (controlModeForce, motors M1..M4). */
#include "controller.h"
#include "stabilizer_types.h"

#include "{name}.h"

/* Ticks of RATE_MAIN_LOOP per policy step: the env's control period of {actor.control_dt_secs} s. */
#define {upper}_TICKS_PER_STEP {ticks}
/* Every motor's normalised force while the failsafe holds: {SAFE_FORCE} (motors off). */
#define {upper}_SAFE_FORCE {SAFE_FORCE}f
/* The look-ahead spacing of the observation, s. */
#define {upper}_LOOKAHEAD_DT_SECS {_c(options["lookahead_dt_secs"])}
#define {upper}_RAD_PER_DEG 0.017453292519943295

/* 1 once an observation, action or force was not finite (the motors then stay at {upper}_SAFE_FORCE until the
 * controller is initialised again); logged by the app as quadgym.failsafe. */
volatile uint8_t {name}_failsafe = 0;

static {name}_state {name}_input;
static {name}_rate_loop {name}_loop;
static float {name}_action[{upper}_ACTION_SIZE];
static float {name}_observation[{upper}_OBSERVATION_SIZE];
static int {name}_acted = 0;

void controllerOutOfTreeInit(void)
{{
    int i, j;
    for (j = 0; j < {upper}_ACTION_HISTORY; ++j) {{
        for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{
            {name}_input.previous_actions[j][i] = 0.0;
        }}
    }}
    for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{
        {name}_action[i] = 0.0f;
    }}
    {name}_input.hover_thrust_fraction = {upper}_HOVER_THRUST_FRACTION;
    {name}_rate_loop_reset(&{name}_loop);
    {name}_acted = 0;
    {name}_failsafe = 0;
}}

bool controllerOutOfTreeTest(void)
{{
    return true;
}}

void controllerOutOfTree(control_t *control, const setpoint_t *setpoint, const sensorData_t *sensors,
                         const state_t *state, const stabilizerStep_t stabilizerStep)
{{
    double rate[3];
    float forces[4];
    int i, j, bad = 0;
    /* The gyro, deg/s about body x (forward), y (left), z (up), in rad/s. */
    rate[0] = {upper}_RAD_PER_DEG * (double)sensors->gyro.x;
    rate[1] = {upper}_RAD_PER_DEG * (double)sensors->gyro.y;
    rate[2] = {upper}_RAD_PER_DEG * (double)sensors->gyro.z;
    if (!{name}_acted || stabilizerStep % {upper}_TICKS_PER_STEP == 0) {{
        {name}_state *s = &{name}_input;
        const double p[3] = {{setpoint->position.x, setpoint->position.y, setpoint->position.z}};
        const double v[3] = {{setpoint->velocity.x, setpoint->velocity.y, setpoint->velocity.z}};
        const double a[3] = {{setpoint->acceleration.x, setpoint->acceleration.y, setpoint->acceleration.z}};
        s->position_in_world_m[0] = state->position.x;
        s->position_in_world_m[1] = state->position.y;
        s->position_in_world_m[2] = state->position.z;
        s->velocity_in_world_mps[0] = state->velocity.x;
        s->velocity_in_world_mps[1] = state->velocity.y;
        s->velocity_in_world_mps[2] = state->velocity.z;
        /* The firmware's (x, y, z, w), world <- body, as quadgym's (w, x, y, z). */
        s->attitude_quaternion[0] = state->attitudeQuaternion.w;
        s->attitude_quaternion[1] = state->attitudeQuaternion.x;
        s->attitude_quaternion[2] = state->attitudeQuaternion.y;
        s->attitude_quaternion[3] = state->attitudeQuaternion.z;
        for (i = 0; i < 3; ++i) {{
            s->body_rate_radps[i] = rate[i];
            s->reference_position_in_world_m[i] = p[i];
            s->reference_velocity_in_world_mps[i] = v[i];
        }}
        /* The setpoint's yaw, deg (read by the observation only with observe_yaw_error). */
        s->reference_yaw_rad = {upper}_RAD_PER_DEG * (double)setpoint->attitude.yaw;
        /* The look-ahead points from the setpoint: r + v t + a t^2 / 2 at t = k * spacing. */
        for (j = 0; j < {upper}_LOOKAHEAD_STEPS; ++j) {{
            double t = (j + 1) * {upper}_LOOKAHEAD_DT_SECS;
            for (i = 0; i < 3; ++i) {{
                s->lookahead_in_world_m[j][i] = p[i] + v[i] * t + 0.5 * a[i] * t * t;
            }}
        }}
        bad |= {name}_observe(s, {name}_observation);
        bad |= {name}_act({name}_observation, {name}_action);
        /* The action history, newest first, as the env's observation holds it. */
        for (j = {upper}_ACTION_HISTORY - 1; j > 0; --j) {{
            for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{
                s->previous_actions[j][i] = s->previous_actions[j - 1][i];
            }}
        }}
        for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{
            s->previous_actions[0][i] = {name}_action[i];
        }}
        {name}_acted = 1;
    }}
    bad |= {name}_forces({name}_action, rate, 1.0 / RATE_MAIN_LOOP, &{name}_loop, forces);
    if (bad) {{
        {name}_failsafe = 1;
    }}
    control->controlMode = controlModeForce;
    for (i = 0; i < 4; ++i) {{
        float f = {name}_failsafe ? {upper}_SAFE_FORCE : forces[i];
        control->normalizedForces[i] = f < 0.0f ? 0.0f : (f > 1.0f ? 1.0f : f);
    }}
}}
"""
    app = f"""/* Generated by quadgym (quadgym-export --target crazyflie). The app's entry point: the controller
 * itself is {name}_controller.c, which the firmware calls every stabilizer tick once CONFIG_CONTROLLER_OOT
 * selects it. */
#include <stdint.h>

#include "app.h"

#include "FreeRTOS.h"
#include "task.h"

#define DEBUG_MODULE "QUADGYM"
#include "debug.h"
#include "log.h"

extern volatile uint8_t {name}_failsafe;

void appMain(void)
{{
    DEBUG_PRINT("quadgym policy {actor.env_id} ({actor.action_mode}) as the out-of-tree controller\\n");
    while (1) {{
        vTaskDelay(M2T(2000));
    }}
}}

LOG_GROUP_START(quadgym)
LOG_ADD(LOG_UINT8, failsafe, &{name}_failsafe)
LOG_GROUP_STOP(quadgym)
"""
    makefile = """# Generated by quadgym: the firmware's out-of-tree build (its examples/app_out_of_tree_controller).
# CRAZYFLIE_BASE is a checkout of bitcraze/crazyflie-firmware: make CRAZYFLIE_BASE=/path/to/crazyflie-firmware
CRAZYFLIE_BASE ?= ../crazyflie-firmware

OOT_CONFIG := $(PWD)/app-config

include $(CRAZYFLIE_BASE)/tools/make/oot.mk
"""
    app_config = "CONFIG_APP_ENABLE=y\nCONFIG_APP_PRIORITY=1\nCONFIG_APP_STACKSIZE=350\nCONFIG_CONTROLLER_OOT=y\n"
    written = {
        "controller": src / f"{name}_controller.c",
        "app": src / f"{name}_app.c",
        "h": h,
        "c": c,
        "makefile": root / "Makefile",
        "kbuild": root / "Kbuild",
        "src_kbuild": src / "Kbuild",
        "app_config": root / "app-config",
    }
    texts = {
        "controller": controller,
        "app": app,
        "makefile": makefile,
        "kbuild": "obj-y += src/\n",
        "src_kbuild": f"obj-y += {name}_controller.o\nobj-y += {name}.o\nobj-y += {name}_app.o\n",
        "app_config": app_config,
    }
    for kind, text in texts.items():
        export._write_bytes(written[kind], text.encode())
    return written


_SHIM = """/* The harness's entry points (quadgym.crazyflie): the firmware structs filled from flat arrays. */
#include <string.h>

#include "controller.h"
#include "stabilizer_types.h"

extern volatile uint8_t {name}_failsafe;

void {name}_harness_init(void)
{{
    controllerOutOfTreeInit();
}}

/* in: position (3), velocity (3), quaternion w x y z (4), gyro deg/s (3), setpoint position (3), velocity (3),
 * acceleration (3). Returns the failsafe flag, or -1 when the controller left controlModeForce. */
int {name}_harness_tick(const double *in, unsigned int tick, float *forces)
{{
    state_t state;
    setpoint_t setpoint;
    sensorData_t sensors;
    control_t control;
    int i;
    memset(&state, 0, sizeof(state));
    memset(&setpoint, 0, sizeof(setpoint));
    memset(&sensors, 0, sizeof(sensors));
    memset(&control, 0, sizeof(control));
    state.position.x = (float)in[0];
    state.position.y = (float)in[1];
    state.position.z = (float)in[2];
    state.velocity.x = (float)in[3];
    state.velocity.y = (float)in[4];
    state.velocity.z = (float)in[5];
    state.attitudeQuaternion.w = (float)in[6];
    state.attitudeQuaternion.x = (float)in[7];
    state.attitudeQuaternion.y = (float)in[8];
    state.attitudeQuaternion.z = (float)in[9];
    sensors.gyro.x = (float)in[10];
    sensors.gyro.y = (float)in[11];
    sensors.gyro.z = (float)in[12];
    setpoint.position.x = (float)in[13];
    setpoint.position.y = (float)in[14];
    setpoint.position.z = (float)in[15];
    setpoint.velocity.x = (float)in[16];
    setpoint.velocity.y = (float)in[17];
    setpoint.velocity.z = (float)in[18];
    setpoint.acceleration.x = (float)in[19];
    setpoint.acceleration.y = (float)in[20];
    setpoint.acceleration.z = (float)in[21];
    setpoint.mode.x = setpoint.mode.y = setpoint.mode.z = modeAbs;
    controllerOutOfTree(&control, &setpoint, &sensors, &state, (stabilizerStep_t)tick);
    for (i = 0; i < 4; ++i) {{
        forces[i] = control.normalizedForces[i];
    }}
    return control.controlMode == controlModeForce ? (int){name}_failsafe : -1;
}}
"""

#: The C dialect of the firmware's headers (anonymous unions), as its own build compiles them.
FIRMWARE_CFLAGS = ("-std=gnu11", "-DCONFIG_CONTROLLER_OOT", "-Wall", "-Wextra", "-Werror")


def _app_sources(app: Path, name: str) -> list[Path]:
    sources = [app / "src" / f"{name}_controller.c", app / "src" / f"{name}.c"]
    missing = [str(s) for s in sources if not s.is_file()]
    if missing:
        raise ConfigError(f"no exported Crazyflie app at {str(app)!r}: missing {', '.join(missing)}")
    return sources


def build_host_library(
    app: str | Path, firmware: str | Path, *, name: str = "quadgym_policy", out: str | Path | None = None
) -> Path:
    """Compiles the app's controller and policy (the files :func:`write_app` wrote into ``app``) with the host's
    C compiler against the firmware's headers in ``firmware`` into a shared library; returns its path. A
    ConfigError when there is no compiler or the build fails (with the compiler's message)."""
    app = Path(app).resolve()
    firmware = Path(firmware).resolve()
    sources = _app_sources(app, name)
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        raise ConfigError("no C compiler (cc or gcc, or $CC) on PATH for the harness")
    build = Path(out) if out is not None else app / "host"
    build.mkdir(parents=True, exist_ok=True)
    shim = build / f"{name}_harness.c"
    shim.write_text(_SHIM.format(name=name))
    lib = build / f"lib{name}_controller.so"
    cmd = [cc, *FIRMWARE_CFLAGS, "-O2", "-shared", "-fPIC", f"-I{app / 'src'}", *_includes(firmware)]
    cmd += [*map(str, sources), str(shim), "-o", str(lib), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise ConfigError(f"the host build of the Crazyflie controller failed: {done.stderr.strip()}")
    return lib


class FirmwareController:
    """The exported controller in a host library (:func:`build_host_library`), called as the firmware calls it."""

    def __init__(self, library: str | Path, name: str = "quadgym_policy") -> None:
        """Loads ``library``, whose entry points are prefixed ``name``."""
        self._lib = ctypes.CDLL(str(library))
        self._init = getattr(self._lib, f"{name}_harness_init")
        self._init.restype = None
        self._tick = getattr(self._lib, f"{name}_harness_tick")
        self._tick.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p]
        self._tick.restype = ctypes.c_int
        self._in = np.zeros(22, np.float64)
        self._forces = np.zeros(4, np.float32)
        self.failsafe = False
        self.reset()

    def reset(self) -> None:
        """``controllerOutOfTreeInit()``."""
        self._init()
        self.failsafe = False

    def tick(
        self,
        observed: NDArray[np.float64],
        true_state: NDArray[np.float64],
        reference: NDArray[np.float64],
        tick: int,
    ) -> NDArray[np.float32]:
        """One firmware tick: ``observed`` (a state row, what the estimator holds) → ``state_t``, the true body
        rates of ``true_state`` → the gyro, ``reference`` (``env.reference``) → ``setpoint_t``; returns the four
        normalised forces (a fresh array)."""
        from quadgym import _core

        quaternion, _ = _core.body_frame_state(observed)
        _, rates = _core.body_frame_state(true_state)
        x = self._in
        x[0:3] = observed[0:3]
        x[3:6] = observed[6:9]
        x[6:10] = quaternion
        x[10:13] = np.degrees(rates)
        x[13:22] = reference[0:9]
        code = self._tick(x.ctypes.data, tick, self._forces.ctypes.data)
        if code < 0:
            raise ConfigError("the controller did not output controlModeForce")
        self.failsafe = bool(code)
        return self._forces.copy()


def harness_options(actor: Any) -> dict[str, Any]:
    """The options of the env the harness flies the controller in: the policy's env, stepped at the firmware's
    1 kHz in ``motor_forces`` mode (the controller's output), its observation delay in control steps scaled to
    the same time. A ConfigError when the physics step does not divide 1 ms, or for a ``body_rates`` policy
    trained with an action delay (the env delays its setpoints, the harness could only delay the forces)."""
    options = dict(actor.options)
    ticks = policy_ticks(actor.control_dt_secs)
    physics = float(options["physics_dt_secs"])
    per_tick = round(1.0 / (MAIN_LOOP_HZ * physics))
    if per_tick < 1 or abs(per_tick * physics * MAIN_LOOP_HZ - 1.0) > 1e-9:
        raise ConfigError(f"physics_dt_secs = {physics} does not divide the firmware's 1 ms tick")

    def scaled(delay: Any) -> Any:
        return [d * ticks for d in delay] if isinstance(delay, list | tuple) else int(delay) * ticks

    if actor.action_mode == "body_rates" and options.get("action_delay_steps") not in (0, [0, 0], (0, 0)):
        raise ConfigError(
            "a body_rates policy trained with action_delay_steps: the env delays its rate setpoints, which the "
            "harness (which delays motor forces) cannot reproduce; train it with action_delay_steps=0"
        )
    options.update(
        action_mode="motor_forces",
        control_decimation=per_tick,
        action_delay_steps=scaled(options.get("action_delay_steps", 0)),
        observation_delay_steps=scaled(options.get("observation_delay_steps", 0)),
    )
    # The harness env's own observation is not used: the controller builds its own from the state.
    options.pop("max_episode_steps", None)
    return options


@dataclass
class Flight:
    """One episode flown through the firmware controller."""

    #: The metrics, as ``quadgym-compare`` computes them (method ``firmware``, set ``harness``).
    episode: Any
    #: The true state before each 1 kHz tick, ``(ticks, 12)``.
    states: NDArray[np.float64]


def fly(controller: FirmwareController, actor: Any, seeds: Sequence[int]) -> list[Flight]:
    """Flies the controller in the harness env (:func:`harness_options`) for each of ``seeds`` (reset with that
    seed, as the policy's own env would be: the same reference, wind and start); returns one :class:`Flight`
    per seed, with the metrics and success rule of ``quadgym-compare``."""
    import gymnasium as gym

    import quadgym  # noqa: F401  (registers the ids)
    from quadgym.train.compare import _episode, rollout

    env = gym.make(actor.env_id, **harness_options(actor))
    base: Any = env.unwrapped
    flights = []
    for seed in seeds:
        controller.reset()
        states: list[NDArray[np.float64]] = []

        def act(_obs: NDArray[np.float32], states: list[NDArray[np.float64]] = states) -> NDArray[np.float64]:
            _, observed = base.observed_state()
            true_state = base.state
            states.append(true_state)
            forces = controller.tick(observed, true_state, base.reference, len(states) - 1)
            return 2.0 * forces.astype(np.float64) - 1.0

        episode = _episode("firmware", "harness", seed, rollout(env, act, seed))
        flights.append(Flight(episode, np.asarray(states)))
    env.close()
    return flights


def mcu_controller_footprint(
    app: str | Path, firmware: str | Path, *, name: str = "quadgym_policy", compiler: str = "arm-none-eabi-gcc"
) -> dict[str, int]:
    """Builds the app's controller and policy for the Crazyflie's Cortex-M4F against the firmware's headers
    (``-O2``, hard float, newlib nano) and measures them: ``flash`` and ``ram`` (static) of a minimal program
    that calls ``controllerOutOfTree``, less those of the same program without it, and ``stack``, the sum of
    the frames of the controller's functions (``-fstack-usage``; an upper bound of the deepest call chain).
    A ConfigError when the compiler is missing or the build fails."""
    from quadgym.export import CORTEX_M4F_FLAGS, _arm_tools, _linked_size

    # The builds run in a temporary folder: every path must be absolute.
    app = Path(app).resolve()
    firmware = Path(firmware).resolve()
    sources = _app_sources(app, name)
    cc, size = _arm_tools(compiler)
    flags = [*CORTEX_M4F_FLAGS, *FIRMWARE_CFLAGS, "-O2", "-ffunction-sections", "-fdata-sections"]
    flags += [f"-I{app / 'src'}", *_includes(Path(firmware))]
    calls = """#include "controller.h"
static control_t control;
static setpoint_t setpoint;
static sensorData_t sensors;
static state_t state;
int main(void)
{
    controllerOutOfTreeInit();
    controllerOutOfTree(&control, &setpoint, &sensors, &state, 0);
    return (int)control.normalizedForces[0];
}
"""
    empty = "int main(void) { return 0; }\n"

    def measured(folder: Path, main: str, files: list[str]) -> tuple[int, int]:
        return _linked_size(cc, size, flags, folder, main, files, f"{compiler} could not build the controller")

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        flash, ram = measured(folder, calls, [str(s) for s in sources])
        flash0, ram0 = measured(folder, empty, [])
        io = sum(int(v) for v in _sizes_of(cc, flags, folder, ["control_t", "setpoint_t", "sensorData_t", "state_t"]))
        frames = 0
        for source in sources:
            obj = folder / (source.stem + ".o")
            subprocess.run([cc, *flags, "-fstack-usage", "-c", str(source), "-o", str(obj)], check=True, cwd=folder)
            for line in (folder / (source.stem + ".su")).read_text().splitlines():
                frames += int(line.split("\t")[1])
    return {"flash": flash - flash0, "ram": ram - ram0 - io, "stack": frames}


def _sizes_of(cc: str, flags: list[str], folder: Path, types: list[str]) -> list[int]:
    """sizeof of the firmware's ``types`` for the target, read from a compile-time array of that size."""
    body = '#include "controller.h"\n' + "".join(f"char size_{t}[sizeof({t})];\n" for t in types)
    (folder / "sizes.c").write_text(body)
    obj = folder / "sizes.o"
    subprocess.run([cc, *flags, "-fcommon", "-c", str(folder / "sizes.c"), "-o", str(obj)], check=True, cwd=folder)
    nm = shutil.which(cc.removesuffix("gcc") + "nm") or "nm"
    out = subprocess.run([nm, "-S", str(obj)], capture_output=True, text=True, check=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3].startswith("size_"):
            sizes[parts[3][5:]] = int(parts[1], 16)
    return [sizes[t] for t in types]
