"""Trained policies out of Python: ONNX and C99 files that map the env's observation to the env's action.

``quadgym-export CHECKPOINT --out DIR`` (or :func:`export`) reads a checkpoint and writes

- ``<name>.onnx`` (opset :data:`ONNX_OPSET`): the deterministic actor with its observation normalisation and its
  action clipping folded in, input ``observation`` (float32, ``[batch, N]``), output ``action`` (float32,
  ``[batch, A]``); the file's metadata (``metadata_props``) holds the env id, its resolved options (JSON), the
  observation layout (JSON), the action mode and size and the control period;
- ``<name>.h`` and ``<name>.c`` (C99): the same actor as ``static const float`` arrays (in flash on a
  microcontroller) and one entry point, ``int <name>_act(const float *observation, float *action)``, with no
  dynamic allocation and no dependency beyond ``<math.h>`` (``tanhf`` and ``isfinite``).

What is read: checkpoints of the fast backend (``quadgym.train.fast``, ``models/<method>.pt`` of
``quadgym-compare --backend fast``) and stable-baselines3 models (``.zip``: PPO, A2C, SAC with the default
``MlpPolicy``; the env id is then given, as SB3 does not store it). Weights are loaded with
``torch.load(weights_only=True)`` and SB3's settings read as JSON, so that nothing in the file runs. RLlib
checkpoint folders (``Algorithm.save_to_path``, PPO's default MLP module; the env id is given) are read with an
unpickler that builds only dicts and numpy arrays.

The actor as data (:class:`Actor`) sits between the two writers, so the ONNX graph and the C code are written
from the same arrays: ``observation → (o − mean) / scale → clip(±obs_clip) → dense layers → clip(±1)``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadgym.errors import ConfigError, QuadgymError

__all__ = [
    "CORTEX_M4F_FLAGS",
    "FORMATS",
    "ONNX_OPSET",
    "TARGETS",
    "Actor",
    "Layer",
    "export",
    "footprint",
    "load_actor",
    "main",
    "mcu_footprint",
    "write_c",
    "write_onnx",
]

#: The ONNX opset of the written graphs (onnxruntime 1.16 and later run it).
ONNX_OPSET = 17
#: What :func:`export` writes, by name.
FORMATS = ("onnx", "c")
#: What ``quadgym-export --target`` writes: the ``--format`` files, or a Crazyflie firmware app
#: (:func:`quadgym.crazyflie.write_app`).
TARGETS = ("files", "crazyflie")
#: The activations a layer may have.
ACTIVATIONS = ("tanh", "relu", "identity")


@dataclass(frozen=True)
class Layer:
    """One dense layer, ``y = activation(weight @ x + bias)``."""

    #: float32, ``(outputs, inputs)``.
    weight: NDArray[np.float32]
    #: float32, ``(outputs,)``.
    bias: NDArray[np.float32]
    #: One of :data:`ACTIVATIONS`.
    activation: str


@dataclass(frozen=True)
class Actor:
    """A deterministic policy as data: normalisation, dense layers, output clipping, and the env it was trained on.

    The action is ``clip(layers(clip((o − obs_mean) / obs_scale, ±obs_clip)), ±1)`` (every quadgym action space
    is ``Box(-1, 1)``). ``obs_scale`` already holds the normaliser's ε, so the formula is exact as written.
    """

    #: The registered id the policy was trained on.
    env_id: str
    #: Its options, as Rust resolved them (``EnvSpec.options()``).
    options: dict[str, Any]
    #: Where the weights came from (``fast``, ``sb3-ppo``, ``sb3-sac``).
    source: str
    #: float32, ``(N,)``.
    obs_mean: NDArray[np.float32]
    #: float32, ``(N,)``: the divisor of the normalisation.
    obs_scale: NDArray[np.float32]
    #: The normalised observation's clip bound (``inf`` for none).
    obs_clip: float
    #: The dense layers, input first.
    layers: tuple[Layer, ...]
    #: The observation layout: ``(start, length, content, unit, low, high)`` per segment.
    observation_layout: list[tuple[int, int, str, str, float, float]] = field(default_factory=list)
    #: The env's control period, s.
    control_dt_secs: float = float("nan")

    @property
    def observation_size(self) -> int:
        """N, the length of the observation."""
        return int(self.obs_mean.shape[0])

    @property
    def action_size(self) -> int:
        """A, the length of the action."""
        return int(self.layers[-1].bias.shape[0])

    @property
    def action_mode(self) -> str:
        """The env's ``action_mode`` option."""
        return str(self.options.get("action_mode", ""))

    def spec(self) -> Any:
        """The env's ``EnvSpec`` (``_core.EnvSpec``), rebuilt from :attr:`env_id` and :attr:`options`."""
        return _spec(self.env_id, dict(self.options))

    def metadata(self) -> dict[str, str]:
        """What the ONNX file's ``metadata_props`` say about the env (all values are strings)."""
        import quadgym

        layout = [
            {"start": s, "length": n, "content": c, "unit": u, "low": lo, "high": hi}
            for s, n, c, u, lo, hi in self.observation_layout
        ]
        return {
            "quadgym.version": quadgym.__version__,
            "quadgym.env_id": self.env_id,
            "quadgym.options": json.dumps(self.options, sort_keys=True),
            "quadgym.observation_layout": json.dumps(layout, ensure_ascii=False),
            "quadgym.observation_size": str(self.observation_size),
            "quadgym.action_mode": self.action_mode,
            "quadgym.action_size": str(self.action_size),
            "quadgym.control_dt_secs": repr(self.control_dt_secs),
            "quadgym.source": self.source,
        }


def _checked(actor: Actor) -> Actor:
    """``actor`` if its shapes chain and its numbers are finite, else a ConfigError naming the first fault."""
    width = actor.observation_size
    if actor.obs_scale.shape != (width,) or not np.all(actor.obs_scale > 0):
        raise ConfigError(f"the actor's observation scale must be {width} positive numbers")
    for k, layer in enumerate(actor.layers):
        if layer.activation not in ACTIVATIONS:
            raise ConfigError(f"layer {k} has activation {layer.activation!r}; allowed: {', '.join(ACTIVATIONS)}")
        if layer.weight.ndim != 2 or layer.weight.shape[1] != width or layer.bias.shape != (layer.weight.shape[0],):
            raise ConfigError(f"layer {k} has weights {layer.weight.shape} and bias {layer.bias.shape} after {width}")
        if not (np.all(np.isfinite(layer.weight)) and np.all(np.isfinite(layer.bias))):
            raise ConfigError(f"layer {k} holds a non-finite weight or bias")
        width = layer.weight.shape[0]
    if not np.all(np.isfinite(actor.obs_mean)):
        raise ConfigError("the actor's observation mean holds a non-finite number")
    return actor


def load_actor(checkpoint: str | Path, *, env_id: str | None = None, env_kwargs: dict[str, Any] | None = None) -> Actor:
    """The deterministic actor of ``checkpoint``.

    - A fast-backend checkpoint (``.pt``) names its env and options; with ``env_id``, a ConfigError unless it was
      trained on that id. ``env_kwargs`` then change the trained options for the deployment, e.g. fix the vehicle
      of a policy trained on drawn ones (``{"params": "crazyflie", "vehicle_blend": None}`` for Robust-v0, whose
      action maps in ``motor_forces`` and ``body_rates`` are built for one vehicle); a ConfigError unless the
      policy's observation layout and action mode stay the same.
    - A stable-baselines3 model (``.zip``: PPO, A2C or SAC with the default ``MlpPolicy`` activations) does not
      name its env: ``env_id`` is required and ``env_kwargs`` gives its options; a ConfigError when the
      network's input or output size is not that env's observation or action size.
    - An RLlib checkpoint folder (``Algorithm.save_to_path`` on the new API stack: PPO's default MLP module, tanh,
      no observation filter): ``env_id`` and ``env_kwargs`` as for SB3.

    Weights are read with ``torch.load(weights_only=True)``, the SB3 model's settings as JSON and RLlib's module
    state by an unpickler that builds only dicts and numpy arrays, so nothing in the file runs; a file that
    would run code when loaded is refused.
    """
    path = Path(checkpoint)
    if not path.exists():
        raise ConfigError(f"checkpoint {str(path)!r} does not exist")
    if path.is_dir():
        if env_id is None:
            raise ConfigError(
                f"{str(path)!r} is a folder (an RLlib checkpoint), which does not say its env: pass env_id (--env)"
            )
        return _checked(_rllib_actor(path, env_id, dict(env_kwargs or {})))
    if path.suffix == ".zip":
        if env_id is None:
            raise ConfigError(
                f"{str(path)!r} is a stable-baselines3 model, which does not say its env: pass env_id (--env)"
            )
        return _checked(_sb3_actor(path, env_id, dict(env_kwargs or {})))
    actor = _fast_actor(path, dict(env_kwargs or {}))
    if env_id is not None and env_id != actor.env_id:
        raise ConfigError(f"checkpoint {str(path)!r} was trained on {actor.env_id!r}, not on {env_id!r}")
    return _checked(actor)


def _spec(env_id: str, kwargs: dict[str, Any]) -> Any:
    from quadgym.envs import ENV_CLASSES, make_spec

    if env_id not in ENV_CLASSES:
        raise ConfigError(f"unknown env id {env_id!r}; allowed: {', '.join(map(repr, ENV_CLASSES))}")
    return make_spec(ENV_CLASSES[env_id]._preset, kwargs, warn=False)


def _sb3_actor(path: Path, env_id: str, env_kwargs: dict[str, Any]) -> Actor:
    """The actor of an SB3 model: PPO/A2C (``mlp_extractor.policy_net`` with tanh, ``action_net``, SB3's clip
    to the action space) or SAC (``actor.latent_pi`` with ReLU, ``actor.mu``, tanh squashing)."""
    import io
    import pickle
    import zipfile

    try:
        import torch
    except ImportError as e:
        raise ConfigError("reading an SB3 model needs torch: pip install 'quadgym[sb3]'") from e
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
            weights = torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)
    except pickle.UnpicklingError as e:
        raise ConfigError(
            f"cannot read {str(path)!r}: its policy.pth holds more than tensors (a pickled object that could run "
            "code when loaded), so quadgym refuses it"
        ) from e
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, RuntimeError, EOFError) as e:
        raise ConfigError(f"cannot read {str(path)!r} as a stable-baselines3 model: {e}") from e
    kwargs = data.get("policy_kwargs", {})
    if not isinstance(kwargs, dict) or ":serialized:" in kwargs or "activation_fn" in kwargs:
        raise ConfigError(
            f"{str(path)!r} sets policy_kwargs that SB3 stores as a pickle (such as activation_fn); quadgym reads "
            "only the default MlpPolicy activations (tanh for PPO/A2C, ReLU for SAC), without unpickling"
        )
    if kwargs.get("use_sde") or kwargs.get("squash_output"):
        raise ConfigError(f"{str(path)!r} uses gSDE (use_sde); quadgym exports only Gaussian MlpPolicy actors")

    def dense(prefix: str, activation: str) -> list[Layer]:
        indices = sorted({int(k[len(prefix) :].split(".")[0]) for k in weights if k.startswith(prefix)})
        return [
            Layer(
                weights[f"{prefix}{i}.weight"].float().numpy().astype(np.float32),
                weights[f"{prefix}{i}.bias"].float().numpy().astype(np.float32),
                activation,
            )
            for i in indices
        ]

    def head(name: str, activation: str) -> Layer:
        return Layer(
            weights[f"{name}.weight"].float().numpy().astype(np.float32),
            weights[f"{name}.bias"].float().numpy().astype(np.float32),
            activation,
        )

    if "action_net.weight" in weights:
        layers, source = [*dense("mlp_extractor.policy_net.", "tanh"), head("action_net", "identity")], "sb3-ppo"
    elif "actor.mu.weight" in weights:
        layers, source = [*dense("actor.latent_pi.", "relu"), head("actor.mu", "tanh")], "sb3-sac"
    else:
        raise ConfigError(
            f"{str(path)!r} holds no PPO/A2C (action_net) or SAC (actor.mu) policy; quadgym exports those"
        )
    spec = _spec(env_id, env_kwargs)
    n, a = spec.observation_size, spec.action_size
    if layers[0].weight.shape[1] != n or layers[-1].weight.shape[0] != a:
        raise ConfigError(
            f"{str(path)!r} maps {layers[0].weight.shape[1]} observations to {layers[-1].weight.shape[0]} actions, "
            f"but {env_id} with these options has {n} and {a} (action_mode={spec.options()['action_mode']!r}): a "
            "model of another env or action mode"
        )
    return Actor(
        env_id=env_id,
        options=spec.options(),
        source=source,
        obs_mean=np.zeros(n, np.float32),
        obs_scale=np.ones(n, np.float32),
        obs_clip=math.inf,
        layers=tuple(layers),
        observation_layout=spec.observation_layout(),
        control_dt_secs=spec.control_dt_secs,
    )


#: What an RLlib module state may hold: an ordered dict of numpy arrays (``numpy._core`` since numpy 2).
_RLLIB_STATE_GLOBALS = {
    ("collections", "OrderedDict"),
    ("numpy", "dtype"),
    ("numpy._core.numeric", "_frombuffer"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy", "ndarray"),
}


def _arrays_only(path: Path) -> Any:
    """Unpickles ``path`` allowing only the globals that build dicts and numpy arrays (as ``torch.load``'s
    ``weights_only`` does for tensors): a pickle that would import anything else, and so could run code, is a
    ConfigError."""
    import pickle

    class Restricted(pickle.Unpickler):
        def find_class(self, module: str, name: str) -> Any:
            if (module, name) not in _RLLIB_STATE_GLOBALS:
                raise pickle.UnpicklingError(f"{module}.{name}")
            return super().find_class(module, name)

    try:
        with path.open("rb") as f:
            return Restricted(f).load()
    except pickle.UnpicklingError as e:
        raise ConfigError(
            f"cannot read {str(path)!r}: it holds more than arrays ({e}: an object that could run code when "
            "loaded), so quadgym refuses it"
        ) from e
    except (OSError, EOFError, ValueError, TypeError) as e:
        raise ConfigError(f"cannot read {str(path)!r} as an RLlib state: {e}") from e


def _rllib_actor(path: Path, env_id: str, env_kwargs: dict[str, Any]) -> Actor:
    """The actor of an RLlib checkpoint folder (``Algorithm.save_to_path``, the new API stack): PPO's default
    MLP module, ``encoder.actor_encoder`` (tanh) then ``pi`` (its first A outputs are the Gaussian's mean), read
    from ``learner_group/learner/rl_module/default_policy/module_state.pkl`` without unpickling anything but
    arrays; the env-to-module connector must be RLlib's default one (no observation filter)."""
    module = path / "learner_group" / "learner" / "rl_module" / "default_policy"
    state_file = module / "module_state.pkl"
    if not state_file.is_file():
        found = sorted(p.name for p in module.glob("module_state.*")) if module.is_dir() else []
        raise ConfigError(
            f"{str(path)!r} is no RLlib checkpoint of one default policy (no {state_file.relative_to(path)}"
            + (f"; found {', '.join(found)}: quadgym reads the pickle form only" if found else "")
            + ")"
        )
    connector = path / "env_runner" / "env_to_module_connector" / "state.pkl"
    if connector.is_file() and _arrays_only(connector):
        raise ConfigError(
            f"{str(path)!r} has an env-to-module connector with state (an observation filter): quadgym exports "
            "only RLlib's default connector"
        )
    weights = _arrays_only(state_file)
    if not isinstance(weights, dict):
        raise ConfigError(f"{str(state_file)!r} holds no module state (a dict of arrays)")

    def dense(prefix: str, activation: str) -> list[Layer]:
        indices = sorted({int(k[len(prefix) :].split(".")[0]) for k in weights if k.startswith(prefix)})
        return [
            Layer(
                np.asarray(weights[f"{prefix}{i}.weight"], np.float32),
                np.asarray(weights[f"{prefix}{i}.bias"], np.float32),
                activation,
            )
            for i in indices
        ]

    hidden = dense("encoder.actor_encoder.net.mlp.", "tanh")
    head = dense("pi.net.mlp.", "identity")
    if not hidden or len(head) != 1:
        raise ConfigError(
            f"{str(path)!r} holds no PPO module with an actor encoder and a one-layer pi head (keys "
            f"{', '.join(sorted(weights)[:4])}, ...); quadgym exports RLlib's default PPO MLP"
        )
    spec = _spec(env_id, env_kwargs)
    n, a = spec.observation_size, spec.action_size
    mean = head[0]
    if mean.weight.shape[0] == 2 * a:  # the Gaussian's mean, then its log std
        mean = Layer(mean.weight[:a], mean.bias[:a], "identity")
    if hidden[0].weight.shape[1] != n or mean.weight.shape[0] != a:
        raise ConfigError(
            f"{str(path)!r} maps {hidden[0].weight.shape[1]} observations to {mean.weight.shape[0]} actions, but "
            f"{env_id} with these options has {n} and {a} (action_mode={spec.options()['action_mode']!r}): a "
            "module of another env or action mode"
        )
    return Actor(
        env_id=env_id,
        options=spec.options(),
        source="rllib-ppo",
        obs_mean=np.zeros(n, np.float32),
        obs_scale=np.ones(n, np.float32),
        obs_clip=math.inf,
        layers=(*hidden, mean),
        observation_layout=spec.observation_layout(),
        control_dt_secs=spec.control_dt_secs,
    )


def _fast_actor(path: Path, overrides: dict[str, Any] | None = None) -> Actor:
    """The actor of a fast-backend checkpoint: skrl's running standard scaler, the policy's mean network; its env's
    options are the checkpoint's with ``overrides`` on top (see :func:`load_actor`)."""
    from quadgym.train import fast

    s = fast._skrl()
    policy, state = fast._policy_and_state(path)
    scaler = policy.agent._observation_preprocessor
    mean = scaler.running_mean.detach().float().numpy().astype(np.float32)
    # skrl divides by sqrt(var) + ε, in float32: the same sum here gives the same divisor bit for bit.
    std = s.torch.sqrt(scaler.running_variance.detach().float())
    scale = (std + scaler.epsilon).numpy().astype(np.float32)
    layers: list[Layer] = []
    modules = list(policy.agent.policy.mean)
    for k, module in enumerate(modules):
        if isinstance(module, s.torch.nn.Linear):
            follows = modules[k + 1] if k + 1 < len(modules) else None
            activation = "tanh" if isinstance(follows, s.torch.nn.Tanh) else "identity"
            layers.append(
                Layer(
                    module.weight.detach().numpy().astype(np.float32),
                    module.bias.detach().numpy().astype(np.float32),
                    activation,
                )
            )
    spec = _spec(state["env_id"], dict(state["env_kwargs"]))
    if overrides:
        trained, spec = spec, _spec(state["env_id"], {**dict(state["env_kwargs"]), **overrides})
        layouts = [s.observation_layout() for s in (trained, spec)]
        modes = [s.options()["action_mode"] for s in (trained, spec)]
        change = None
        if layouts[0] != layouts[1]:
            there, here = (f"{sum(seg[1] for seg in lay)} values in {len(lay)} segments" for lay in layouts)
            change = ("observation layout", there, here)
        elif modes[0] != modes[1]:
            change = ("action mode", repr(modes[0]), repr(modes[1]))
        if change is not None:
            what, there, here = change
            raise ConfigError(
                f"the options {overrides} change the {what} the policy of {str(path)!r} was trained with "
                f"({there} there, {here} with them); only options that leave its inputs and outputs alone can"
            )
    return Actor(
        env_id=state["env_id"],
        options=spec.options(),
        source="fast",
        obs_mean=mean,
        obs_scale=scale,
        obs_clip=float(scaler.clip_threshold),
        layers=tuple(layers),
        observation_layout=spec.observation_layout(),
        control_dt_secs=spec.control_dt_secs,
    )


def write_onnx(actor: Actor, path: str | Path, *, opset: int = ONNX_OPSET) -> Path:
    """Writes ``actor`` as an ONNX graph (input ``observation``, output ``action``, a dynamic batch) to ``path``."""
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError as e:
        raise ConfigError("ONNX export needs onnx: pip install 'quadgym[export]'") from e
    actor = _checked(actor)
    if not isinstance(opset, int) or not 13 <= opset <= onnx.defs.onnx_opset_version():
        raise ConfigError(
            f"invalid ONNX opset {opset!r}; expected 13 to {onnx.defs.onnx_opset_version()} (this onnx's newest)"
        )
    n, a = actor.observation_size, actor.action_size
    init = [
        numpy_helper.from_array(actor.obs_mean, "obs_mean"),
        numpy_helper.from_array(actor.obs_scale, "obs_scale"),
        numpy_helper.from_array(np.array(-actor.obs_clip, np.float32), "obs_clip_low"),
        numpy_helper.from_array(np.array(actor.obs_clip, np.float32), "obs_clip_high"),
        numpy_helper.from_array(np.array(-1.0, np.float32), "action_low"),
        numpy_helper.from_array(np.array(1.0, np.float32), "action_high"),
    ]
    nodes = [
        helper.make_node("Sub", ["observation", "obs_mean"], ["centred"]),
        helper.make_node("Div", ["centred", "obs_scale"], ["scaled"]),
        helper.make_node("Clip", ["scaled", "obs_clip_low", "obs_clip_high"], ["x0"]),
    ]
    x = "x0"
    for k, layer in enumerate(actor.layers):
        init += [numpy_helper.from_array(layer.weight, f"w{k}"), numpy_helper.from_array(layer.bias, f"b{k}")]
        nodes.append(helper.make_node("Gemm", [x, f"w{k}", f"b{k}"], [f"z{k}"], transB=1))
        x = f"z{k}"
        if layer.activation != "identity":
            nodes.append(helper.make_node(layer.activation.capitalize(), [x], [f"h{k}"]))
            x = f"h{k}"
    nodes.append(helper.make_node("Clip", [x, "action_low", "action_high"], ["action"]))
    graph = helper.make_graph(
        nodes,
        "quadgym_policy",
        [helper.make_tensor_value_info("observation", TensorProto.FLOAT, ["batch", n])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", a])],
        init,
    )
    import quadgym

    model = helper.make_model(
        graph,
        producer_name="quadgym",
        producer_version=quadgym.__version__,
        opset_imports=[helper.make_opsetid("", opset)],
        doc_string=f"{actor.env_id} policy ({actor.source}): observation (N={n}) -> action (A={a}, "
        f"action_mode={actor.action_mode}); normalisation and clipping included",
    )
    # The oldest IR version that carries the opset, not this onnx's newest: runtimes read back only so far.
    model.ir_version = helper.find_min_ir_version_for(list(model.opset_import))
    helper.set_model_props(model, actor.metadata())
    onnx.checker.check_model(model, full_check=True)
    out = Path(path)
    _write_bytes(out, model.SerializeToString())
    return out


def _c_name(name: str) -> str:
    from quadgym import _core

    _core.check_c_identifier(name)
    return name


def _cfloat(value: float) -> str:
    """``value`` as a C float literal; 9 significant digits give every float32 back exactly."""
    text = f"{value:.9g}"
    return f"{text}f" if any(c in text for c in ".en") else f"{text}.0f"


def _floats(values: NDArray[np.float32], per_line: int = 6) -> str:
    items = [_cfloat(float(v)) for v in np.ravel(values)]
    lines = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return "{\n    " + ",\n    ".join(lines) + "\n}"


def write_c(
    actor: Actor, folder: str | Path, name: str = "quadgym_policy", *, static_buffers: bool = False
) -> tuple[Path, Path]:
    """Writes ``<name>.h`` and ``<name>.c`` (C99) into ``folder``; returns their paths.

    The entry point ``int <name>_act(const float *observation, float *action)`` returns 0, or 1 when an
    observation or action component is not finite; then every action component is 0 and the caller chooses the
    safe output. The weights are ``static const float``; two buffers of the widest layer are on the stack, or
    with ``static_buffers`` in static RAM (for a small task stack, as the Crazyflie's stabilizer has).

    The files also hold, written by Rust from the env's own definitions (``quadgym_env_core::codegen``), the
    observation builder ``int <name>_observe(const <name>_state *, float *)`` and, in the ``motor_forces`` and
    ``body_rates`` modes, the action map ``<name>_forces`` to normalised motor forces (with the rate loop).
    """
    actor = _checked(actor)
    name = _c_name(name)
    spec = actor.spec()
    upper = name.upper()
    n, a = actor.observation_size, actor.action_size
    if (n, a) != (spec.observation_size, spec.action_size):
        raise ConfigError(
            f"the actor maps {n} observations to {a} actions, but {actor.env_id} with its options has "
            f"{spec.observation_size} and {spec.action_size}"
        )
    declarations, definitions = spec.deployment_c(name)
    width = max([n] + [layer.weight.shape[0] for layer in actor.layers])
    import quadgym

    banner = (
        f"/* Generated by quadgym {quadgym.__version__} (quadgym-export) from a {actor.source} checkpoint of "
        f"{actor.env_id}.\n * action_mode={actor.action_mode}, control period {actor.control_dt_secs} s. Do not "
        "edit: export again instead. */\n"
    )
    layout = "\n".join(
        f" *   [{s}, {s + k}) {c} ({u}), in [{lo:g}, {hi:g}]" for s, k, c, u, lo, hi in actor.observation_layout
    )
    buffers_note = (
        f"its two buffers ({2 * width * 4} bytes) are static"
        if static_buffers
        else f"the stack holds {2 * width * 4} bytes of buffers"
    )
    storage = "static float" if static_buffers else "float"
    header = f"""{banner}#ifndef {upper}_H
#define {upper}_H

#ifdef __cplusplus
extern "C" {{
#endif

{declarations}
/* The policy's action for one observation (float32, the env's layout:
{layout}
 * ). Each action component lies in [-1, 1], in the env's action_mode. Returns 0, or 1 when an observation or
 * action component is not finite: then every action component is 0 and the caller picks the safe output.
 * No allocation; {buffers_note}. */
int {name}_act(const float observation[{upper}_OBSERVATION_SIZE], float action[{upper}_ACTION_SIZE]);

#ifdef __cplusplus
}}
#endif

#endif /* {upper}_H */
"""
    arrays = [
        f"static const float {name}_obs_mean[{n}] = {_floats(actor.obs_mean)};",
        f"static const float {name}_obs_scale[{n}] = {_floats(actor.obs_scale)};",
    ]
    calls = []
    src, dst = "x", "y"
    for k, layer in enumerate(actor.layers):
        rows, cols = layer.weight.shape
        arrays.append(f"static const float {name}_w{k}[{rows * cols}] = {_floats(layer.weight)};")
        arrays.append(f"static const float {name}_b{k}[{rows}] = {_floats(layer.bias)};")
        act = ACTIVATIONS.index(layer.activation)
        calls.append(f"    {name}_dense({name}_w{k}, {name}_b{k}, {src}, {cols}, {rows}, {act}, {dst});")
        src, dst = dst, src
    clip = "1e30f" if not math.isfinite(actor.obs_clip) else _cfloat(actor.obs_clip)
    source = f"""{banner}#include "{name}.h"

#include <math.h>

#define {upper}_WIDTH {width}

{chr(10).join(arrays)}

/* y = activation(w x + b), w row-major (outputs x inputs); activation 0 tanh, 1 relu, 2 identity. */
static void {name}_dense(const float *w, const float *b, const float *x, int inputs, int outputs, int activation,
                         float *y)
{{
    int j, i;
    for (j = 0; j < outputs; ++j) {{
        const float *row = w + j * inputs;
        float acc = 0.0f;
        for (i = 0; i < inputs; ++i) {{
            acc += row[i] * x[i];
        }}
        acc += b[j];
        y[j] = activation == 0 ? tanhf(acc) : activation == 1 ? (acc > 0.0f ? acc : 0.0f) : acc;
    }}
}}

int {name}_act(const float observation[{upper}_OBSERVATION_SIZE], float action[{upper}_ACTION_SIZE])
{{
    {storage} x[{upper}_WIDTH];
    {storage} y[{upper}_WIDTH];
    int i, bad = 0;
    for (i = 0; i < {upper}_OBSERVATION_SIZE; ++i) {{
        float v = (observation[i] - {name}_obs_mean[i]) / {name}_obs_scale[i];
        if (!isfinite(observation[i])) {{
            bad = 1;
        }}
        x[i] = v < -{clip} ? -{clip} : (v > {clip} ? {clip} : v);
    }}
{chr(10).join(calls)}
    for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{
        float v = {src}[i];
        if (!isfinite(v)) {{
            bad = 1;
        }}
        action[i] = v < -1.0f ? -1.0f : (v > 1.0f ? 1.0f : v);
    }}
    if (bad) {{
        for (i = 0; i < {upper}_ACTION_SIZE; ++i) {{
            action[i] = 0.0f;
        }}
        return 1;
    }}
    return 0;
}}

/* The observation builder and the action map, written by quadgym's Rust from the env's definitions. */
{definitions}"""
    out = Path(folder)
    h, c = out / f"{name}.h", out / f"{name}.c"
    _write_bytes(h, header.encode())
    _write_bytes(c, source.encode())
    return h, c


def footprint(actor: Actor) -> dict[str, int]:
    """Bytes the C policy needs, counted from its arrays: ``weights`` (``static const``, flash) and ``stack``
    (the two layer buffers; the compiler's own frame comes on top). Measure the code with ``size`` after
    compiling."""
    weights = actor.obs_mean.size + actor.obs_scale.size
    weights += sum(layer.weight.size + layer.bias.size for layer in actor.layers)
    width = max([actor.observation_size] + [layer.weight.shape[0] for layer in actor.layers])
    return {"weights": 4 * int(weights), "stack": 2 * 4 * int(width)}


#: The Crazyflie 2.x's MCU, an STM32F405: a Cortex-M4 with its single-precision FPU, hard-float calls.
CORTEX_M4F_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")


def mcu_footprint(c_file: str | Path, *, compiler: str = "arm-none-eabi-gcc") -> dict[str, int]:
    """Compiles an exported C policy for the Crazyflie's Cortex-M4F (``-O2``, hard float) and measures it.

    Returns ``flash`` (code and constant weights, with ``tanhf`` and what it pulls from newlib's libm),
    ``ram`` (static data: 0 for the policy) and ``stack`` (the entry point's frame, from ``-fstack-usage``),
    in bytes. The flash and RAM are those of a minimal program calling the policy, less those of the same
    program without it. A ConfigError when the compiler is missing (Debian: ``apt install gcc-arm-none-eabi
    libnewlib-arm-none-eabi``) or the build fails.
    """
    import subprocess
    import tempfile

    c_path = Path(c_file).resolve()
    header = c_path.with_suffix(".h")
    if not c_path.is_file() or not header.is_file():
        raise ConfigError(f"no exported C policy at {str(c_path)!r} (and its .h beside it)")
    cc, size = _arm_tools(compiler)
    name = c_path.stem
    flags = [*CORTEX_M4F_FLAGS, "-std=c99", "-O2", "-ffunction-sections", "-fdata-sections", f"-I{c_path.parent}"]

    def measured(folder: Path, main: str, sources: list[str]) -> tuple[int, int]:
        return _linked_size(cc, size, flags, folder, main, sources, f"{compiler} could not build {str(c_path)!r}")

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        calls = (
            f'#include "{name}.h"\n'
            f"static float obs[{name.upper()}_OBSERVATION_SIZE];\n"
            f"static float act[{name.upper()}_ACTION_SIZE];\n"
            f"int main(void) {{ return {name}_act(obs, act); }}\n"
        )
        io = 4 * (
            int(_define(header, f"{name.upper()}_OBSERVATION_SIZE"))
            + int(_define(header, f"{name.upper()}_ACTION_SIZE"))
        )
        empty = "int main(void) { return 0; }\n"
        flash, ram = measured(folder, calls, [str(c_path)])
        flash0, ram0 = measured(folder, empty, [])
        obj = folder / f"{name}.o"
        subprocess.run([cc, *flags, "-fstack-usage", "-c", str(c_path), "-o", str(obj)], check=True, cwd=folder)
        usage = (folder / f"{name}.su").read_text()
    stack = max(int(line.split("\t")[1]) for line in usage.splitlines() if f"{name}_act" in line)
    return {"flash": flash - flash0, "ram": ram - ram0 - io, "stack": stack}


#: newlib nano, no OS, unused sections dropped: how the MCU builds are linked.
ARM_LINK_FLAGS = ("--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections")


def _arm_tools(compiler: str) -> tuple[str, str]:
    """The paths of ``compiler`` and its ``size``; a ConfigError saying how to install them when missing."""
    import shutil

    cc = shutil.which(compiler)
    size = shutil.which(compiler.removesuffix("gcc") + "size")
    if cc is None or size is None:
        raise ConfigError(
            f"{compiler} (and its size) is not on PATH; on Debian: "
            "apt install gcc-arm-none-eabi libnewlib-arm-none-eabi"
        )
    return cc, size


def _linked_size(
    cc: str, size: str, flags: Sequence[str], folder: Path, main: str, sources: Sequence[str], failure: str
) -> tuple[int, int]:
    """(flash, static RAM) in bytes of the program ``main`` (C source) linked with ``sources``: text + data, and
    data + bss of ``size``. A ConfigError starting with ``failure`` when the build fails."""
    import subprocess

    (folder / "main.c").write_text(main)
    elf = folder / "main.elf"
    cmd = [cc, *flags, str(folder / "main.c"), *sources, *ARM_LINK_FLAGS, "-lm", "-o", str(elf)]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=folder)
    if done.returncode != 0:
        raise ConfigError(f"{failure}: {done.stderr.strip()}")
    out = subprocess.run([size, str(elf)], capture_output=True, text=True, check=True).stdout
    text, data, bss = (int(v) for v in out.splitlines()[1].split()[:3])
    return text + data, data + bss


def _define(header: Path, macro: str) -> str:
    for line in header.read_text().splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[:2] == ["#define", macro]:
            return parts[2]
    raise ConfigError(f"{str(header)!r} defines no {macro}")


def _write_bytes(path: Path, data: bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file beside it, so a failed write leaves no half file."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        tmp.replace(path)
    except OSError as e:
        if tmp.is_file():
            tmp.unlink()
        raise ConfigError(f"cannot write {str(path)!r}: {e.strerror or e}") from e


def export(
    checkpoint: str | Path,
    out: str | Path,
    *,
    formats: Sequence[str] = FORMATS,
    name: str = "quadgym_policy",
    env_id: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    opset: int = ONNX_OPSET,
) -> dict[str, Path]:
    """Writes ``checkpoint``'s actor into ``out`` in each of ``formats`` (:data:`FORMATS`); returns the paths by
    kind (``onnx``, ``h``, ``c``). ``env_id`` and ``env_kwargs`` are those of :func:`load_actor`."""
    _check_request(formats, name)
    return _write(load_actor(checkpoint, env_id=env_id, env_kwargs=env_kwargs), out, formats, name, opset)


def _check_request(formats: Sequence[str], name: str) -> None:
    """A ConfigError for an unknown format or a name that is no C identifier, before any file is read."""
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise ConfigError(f"unknown export format {bad[0] if bad else None!r}; allowed: {', '.join(FORMATS)}")
    _c_name(name)


def _write(actor: Actor, out: str | Path, formats: Sequence[str], name: str, opset: int) -> dict[str, Path]:
    written: dict[str, Path] = {}
    if "onnx" in formats:
        written["onnx"] = write_onnx(actor, Path(out) / f"{name}.onnx", opset=opset)
    if "c" in formats:
        written["h"], written["c"] = write_c(actor, out, name)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """The ``quadgym-export`` command."""
    p = argparse.ArgumentParser(
        prog="quadgym-export",
        description="Export a trained quadgym policy as ONNX and C99 (observation -> action, normalisation and "
        "clipping included).",
    )
    import quadgym

    p.add_argument("--version", action="version", version=f"quadgym-export (quadgym) {quadgym.__version__}")
    p.add_argument(
        "checkpoint",
        help="a fast-backend checkpoint (.pt), a stable-baselines3 model (.zip) or an RLlib checkpoint folder",
    )
    p.add_argument("--out", required=True, help="the folder to write into")
    p.add_argument("--format", nargs="+", default=list(FORMATS), help=f"of {', '.join(FORMATS)} (default: all)")
    p.add_argument("--name", default="quadgym_policy", help="the files' stem and the C prefix")
    p.add_argument("--env", help="the env id (required for SB3 and RLlib; a .pt checkpoint must match it)")
    p.add_argument(
        "--env-options",
        metavar="JSON",
        help="the env's keyword arguments for an SB3 or RLlib model, as a JSON object: "
        '\'{"action_mode": "thrust_accel"}\'; for a fast-backend checkpoint, changes to its trained options that '
        'keep its observations and action mode (e.g. the one vehicle to deploy on: \'{"params": "crazyflie", '
        '"vehicle_blend": null}\')',
    )
    p.add_argument("--opset", type=int, default=ONNX_OPSET, help=f"the ONNX opset (default {ONNX_OPSET})")
    p.add_argument(
        "--target",
        default="files",
        help="files (the --format files) or crazyflie (an out-of-tree controller app for the Crazyflie firmware; "
        "a motor_forces or body_rates policy)",
    )
    p.add_argument(
        "--mcu-size",
        action="store_true",
        help="also build the C policy for the Crazyflie's Cortex-M4F (arm-none-eabi-gcc) and print its size",
    )
    args = p.parse_args(argv)
    try:
        env_kwargs = None
        if args.env_options is not None:
            try:
                env_kwargs = json.loads(args.env_options)
            except json.JSONDecodeError as e:
                raise ConfigError(f"--env-options is not JSON: {e}") from e
            if not isinstance(env_kwargs, dict):
                raise ConfigError(f"--env-options must be a JSON object, got {args.env_options!r}")
        if args.target not in TARGETS:
            raise ConfigError(f"unknown target {args.target!r}; allowed: {', '.join(TARGETS)}")
        _check_request(args.format, args.name)
        actor = load_actor(args.checkpoint, env_id=args.env, env_kwargs=env_kwargs)
        if args.target == "crazyflie":
            from quadgym import crazyflie

            written = crazyflie.write_app(actor, args.out, args.name)
        else:
            written = _write(actor, args.out, args.format, args.name, args.opset)
    except QuadgymError as e:
        print(f"quadgym-export: error: {e}", file=sys.stderr)
        return 2
    for kind, path in written.items():
        print(f"wrote {path} ({kind})")
    if args.mcu_size:
        try:
            if args.target == "crazyflie":
                from quadgym import crazyflie

                mcu = crazyflie.mcu_controller_footprint(args.out, crazyflie.firmware_dir(), name=args.name)
                what, stack = "controller and policy", "stack at most"
            elif "c" in written:
                mcu, what, stack = mcu_footprint(written["c"]), "policy", "stack"
            else:
                raise ConfigError("--mcu-size needs --format c")
        except QuadgymError as e:
            print(f"quadgym-export: error: {e}", file=sys.stderr)
            return 2
        print(
            f"Cortex-M4F {what} (arm-none-eabi-gcc -O2, hard float): flash {mcu['flash']} bytes, static RAM "
            f"{mcu['ram']} bytes, {stack} {mcu['stack']} bytes"
        )
    sizes = footprint(actor)
    print(
        f"policy: {actor.env_id}, action_mode={actor.action_mode}, N={actor.observation_size} -> A={actor.action_size}"
        f", layers {' -> '.join(str(layer.weight.shape[0]) for layer in actor.layers)}; C weights {sizes['weights']} "
        f"bytes (flash), buffers {sizes['stack']} bytes (stack)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
