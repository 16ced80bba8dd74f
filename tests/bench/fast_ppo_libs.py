"""End-to-end PPO training throughput of candidate libraries on quadgym's native batch.

``OPENBLAS_NUM_THREADS=1 python tests/bench/fast_ppo_libs.py [--libs skrl torchrl] [--envs 256 1024]``, after
``make py-develop`` and ``pip install skrl torchrl``: the first step of the fast-PPO-backend issue ("choose the
library by measurement"). Each library trains PPO on ``quadgym/Hover-v0`` (reduced model, default control)
through quadgym's batched Rust env, one Rust call per step for all envs, CPU only, with the same policy and value
networks (two hidden layers of 64, tanh), the same rollout of 32 steps per env, 4 epochs and 4 minibatches.
The figure is env-steps/s over the whole training (sampling and learning), after one warm-up update.

Neither library is a dependency of quadgym; this script only measures them.
"""

from __future__ import annotations

import argparse
import json
import time
import types
from typing import Any

import gymnasium as gym
import quadgym  # noqa: F401  (registers the ids)
from quadgym import _core
from quadgym.envs import resolve, spaces

ROLLOUT = 32
EPOCHS = 4
MINIBATCHES = 4
HIDDEN = 64


def _native_batch(num_envs: int, threads: int, same_step: bool) -> tuple[Any, gym.spaces.Box, gym.spaces.Box]:
    _, config_json = resolve("hover", {})
    observation_space, action_space = spaces(config_json)
    return _core.QuadVecEnv(config_json, num_envs, threads, same_step), observation_space, action_space


def bench_skrl(num_envs: int, updates: int, threads: int, seed: int) -> float:
    import torch
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.envs.wrappers.torch.base import Wrapper
    from skrl.memories.torch import RandomMemory
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
    from skrl.trainers.torch import SequentialTrainer

    torch.manual_seed(seed)
    core, obs_space, act_space = _native_batch(num_envs, threads, same_step=True)

    class Native(Wrapper):
        """skrl's view of the batch: SAME_STEP autoreset, torch tensors shared with the numpy outputs."""

        def __init__(self) -> None:
            self._env = core
            # The base class reads the sizes and spaces from here.
            self._unwrapped = types.SimpleNamespace(
                num_envs=num_envs, observation_space=obs_space, action_space=act_space
            )
            self._device = torch.device("cpu")

        def reset(self) -> tuple[torch.Tensor, dict[str, Any]]:
            obs, *_ = core.reset(seed, None)
            return torch.from_numpy(obs), {}

        def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, ...]:
            obs, rew, term, trunc, *_ = core.step(actions.detach().double().clamp(-1.0, 1.0).numpy())
            return (
                torch.from_numpy(obs),
                torch.from_numpy(rew).float().view(-1, 1),
                torch.from_numpy(term).view(-1, 1),
                torch.from_numpy(trunc).view(-1, 1),
                {},
            )

        def state(self) -> None:
            return None

        def render(self, *args: Any, **kwargs: Any) -> None:
            return None

        def close(self) -> None:
            return None

    env = Native()
    n_obs, n_act = obs_space.shape[0], act_space.shape[0]

    class Policy(GaussianMixin, Model):
        def __init__(self) -> None:
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device="cpu")
            GaussianMixin.__init__(self, clip_actions=False)
            self.net = torch.nn.Sequential(
                torch.nn.Linear(n_obs, HIDDEN), torch.nn.Tanh(), torch.nn.Linear(HIDDEN, HIDDEN), torch.nn.Tanh()
            )
            self.mean = torch.nn.Linear(HIDDEN, n_act)
            self.log_std = torch.nn.Parameter(torch.zeros(n_act))

        def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
            return self.mean(self.net(inputs["observations"])), {"log_std": self.log_std}

    class Value(DeterministicMixin, Model):
        def __init__(self) -> None:
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device="cpu")
            DeterministicMixin.__init__(self)
            self.net = torch.nn.Sequential(
                torch.nn.Linear(n_obs, HIDDEN),
                torch.nn.Tanh(),
                torch.nn.Linear(HIDDEN, HIDDEN),
                torch.nn.Tanh(),
                torch.nn.Linear(HIDDEN, 1),
            )

        def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
            return self.net(inputs["observations"]), {}

    cfg = PPO_CFG(rollouts=ROLLOUT, learning_epochs=EPOCHS, mini_batches=MINIBATCHES, learning_rate=3e-4)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = PPO(
        models={"policy": Policy(), "value": Value()},
        memory=RandomMemory(memory_size=ROLLOUT, num_envs=num_envs, device="cpu"),
        observation_space=obs_space,
        action_space=act_space,
        device="cpu",
        cfg=cfg,
    )
    warm = SequentialTrainer(env=env, agents=agent, cfg={"timesteps": ROLLOUT, "disable_progressbar": True})
    warm.train()
    trainer = SequentialTrainer(
        env=env, agents=agent, cfg={"timesteps": ROLLOUT * updates, "disable_progressbar": True}
    )
    start = time.perf_counter()
    trainer.train()
    return num_envs * ROLLOUT * updates / (time.perf_counter() - start)


def bench_torchrl(num_envs: int, updates: int, threads: int, seed: int) -> float:
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.collectors import Collector
    from torchrl.data import Bounded, Composite, LazyTensorStorage, ReplayBuffer, Unbounded
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
    from torchrl.envs import EnvBase
    from torchrl.modules import NormalParamExtractor, ProbabilisticActor, TanhNormal, ValueOperator
    from torchrl.objectives import ClipPPOLoss
    from torchrl.objectives.value import GAE

    torch.manual_seed(seed)
    # NEXT_STEP: torchrl's collector resets finished envs itself, through `_reset` masks (quadgym's reset_mask).
    core, obs_space, act_space = _native_batch(num_envs, threads, same_step=False)
    n_obs, n_act = obs_space.shape[0], act_space.shape[0]
    batch = torch.Size([num_envs])

    class Native(EnvBase):
        def __init__(self) -> None:
            super().__init__(device="cpu", batch_size=batch)
            self.observation_spec = Composite(
                observation=Unbounded(shape=(num_envs, n_obs), dtype=torch.float32), shape=batch
            )
            self.action_spec = Bounded(low=-1.0, high=1.0, shape=(num_envs, n_act), dtype=torch.float32)
            self.reward_spec = Unbounded(shape=(num_envs, 1), dtype=torch.float32)
            self._first = True

        def _out(self, obs: Any, term: Any, trunc: Any, rew: Any = None) -> TensorDict:
            t = torch.from_numpy(term).view(-1, 1)
            u = torch.from_numpy(trunc).view(-1, 1)
            out = {"observation": torch.from_numpy(obs), "terminated": t, "truncated": u, "done": t | u}
            if rew is not None:
                out["reward"] = torch.from_numpy(rew).float().view(-1, 1)
            return TensorDict(out, batch_size=batch)

        def _reset(self, td: TensorDict | None) -> TensorDict:
            if self._first or td is None or "_reset" not in td:
                obs, _, term, trunc, *_ = core.reset(seed if self._first else None, None)
                self._first = False
            else:
                obs, _, term, trunc, *_ = core.reset(None, td["_reset"].view(-1).numpy())
            return self._out(obs, term, trunc)

        def _step(self, td: TensorDict) -> TensorDict:
            obs, rew, term, trunc, *_ = core.step(td["action"].detach().double().numpy())
            return self._out(obs, term, trunc, rew)

        def _set_seed(self, s: int | None) -> None:
            return None

    env = Native()

    def mlp(out: int) -> torch.nn.Module:
        return torch.nn.Sequential(
            torch.nn.Linear(n_obs, HIDDEN),
            torch.nn.Tanh(),
            torch.nn.Linear(HIDDEN, HIDDEN),
            torch.nn.Tanh(),
            torch.nn.Linear(HIDDEN, out),
        )

    actor = ProbabilisticActor(
        TensorDictModule(
            torch.nn.Sequential(mlp(2 * n_act), NormalParamExtractor()),
            in_keys=["observation"],
            out_keys=["loc", "scale"],
        ),
        spec=env.action_spec,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        return_log_prob=True,
    )
    value = ValueOperator(mlp(1), in_keys=["observation"])
    frames = num_envs * ROLLOUT
    collector = Collector(env, actor, frames_per_batch=frames, total_frames=frames * (updates + 1))
    buffer = ReplayBuffer(storage=LazyTensorStorage(frames), sampler=SamplerWithoutReplacement())
    advantage = GAE(gamma=0.99, lmbda=0.95, value_network=value, average_gae=True)
    loss = ClipPPOLoss(actor_network=actor, critic_network=value, clip_epsilon=0.2, entropy_bonus=False)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)
    start = 0.0
    for i, data in enumerate(collector):
        if i == 1:
            start = time.perf_counter()
        for _ in range(EPOCHS):
            with torch.no_grad():
                advantage(data)
            buffer.extend(data.reshape(-1))
            for _ in range(MINIBATCHES):
                terms = loss(buffer.sample(frames // MINIBATCHES))
                total = terms["loss_objective"] + terms["loss_critic"]
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
                optim.step()
                optim.zero_grad()
        collector.update_policy_weights_()
    collector.shutdown()
    return frames * updates / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--libs", nargs="+", default=["skrl", "torchrl"])
    p.add_argument("--envs", nargs="+", type=int, default=[256, 1024])
    p.add_argument("--updates", type=int, default=10)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()
    benches = {"skrl": bench_skrl, "torchrl": bench_torchrl}
    results: dict[str, float] = {}
    for lib in args.libs:
        for n in args.envs:
            rate = benches[lib](n, args.updates, args.threads, seed=0)
            results[f"{lib}_{n}"] = rate
            print(f"{lib:<8} {n:>5} envs: {rate:>10,.0f} env-steps/s (training, end to end)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
