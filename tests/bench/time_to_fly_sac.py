"""Time to fly with an off-policy learner: ``OPENBLAS_NUM_THREADS=1 python tests/bench/time_to_fly_sac.py``.

skrl's SAC (``skrl.agents.torch.sac``) on quadgym's native batch of ``quadgym/Hover-v0`` (the fast backend's batch
and its SAME_STEP autoreset, ``quadgym.train.fast``), with Learning to Fly's shape of learner: two hidden layers of
64 (ReLU) for the actor and both critics, a replay batch of ``--batch`` transitions, ``--gradient-steps`` updates
per step of the ``--n-envs`` batch. Every ``--eval-every`` env steps the training pauses and its deterministic
policy flies the time-to-fly benchmark's hover milestone (``tests/bench/time_to_fly.py``: within 5 cm for the last
5 s of all 10 evaluation episodes); the evaluation's time is not counted. It stops at the milestone or at
``--max-secs`` of training and prints, per evaluation, the training wall time, the env steps and updates done and
the episodes that passed, and the mean time of one SAC update (skrl's ``Stats / Algorithm update time (ms)``).

A time here is that of the first evaluation that passes within one run, which favours SAC against the PPO
benchmark, where each budget is a separate training from scratch. A truncated episode bootstraps from the next
episode's first observation (skrl's memory keeps ``terminated`` only): Hover-v0's episodes are long, so this
touches few transitions.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from quadgym.train import fast
from time_to_fly import hover_passes  # beside this script, which Python puts first on sys.path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, default=32)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--gradient-steps", type=int, default=1, help="SAC updates per step of the batch")
    p.add_argument("--learning-starts", type=int, default=10_000, help="env steps before the first update")
    p.add_argument("--eval-every", type=int, default=100_000, help="env steps between evaluations")
    p.add_argument("--max-secs", type=float, default=120.0, help="training wall seconds before giving up")
    p.add_argument("--json", help="also write the results to this file")
    args = p.parse_args()

    import torch
    from skrl.agents.torch.sac import SAC, SAC_CFG
    from skrl.memories.torch import RandomMemory
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    env_id = "quadgym/Hover-v0"
    spec, obs_space, act_space, _ = fast._spaces(env_id, {})
    reset_batch, step_batch = fast._batch(spec, args.n_envs, 1, 0)
    n_obs, n_act = obs_space.shape[0], act_space.shape[0]

    def mlp(inputs: int, out: int, squash: bool = False) -> Any:
        layers = [torch.nn.Linear(inputs, 64), torch.nn.ReLU(), torch.nn.Linear(64, 64), torch.nn.ReLU()]
        layers.append(torch.nn.Linear(64, out))
        if squash:
            layers.append(torch.nn.Tanh())
        return torch.nn.Sequential(*layers)

    class Actor(GaussianMixin, Model):  # type: ignore[misc]
        def __init__(self) -> None:
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device="cpu")
            GaussianMixin.__init__(self, clip_actions=True, clip_log_std=True, min_log_std=-20, max_log_std=2)
            self.net = mlp(n_obs, n_act, squash=True)
            self.log_std = torch.nn.Parameter(torch.zeros(n_act))

        def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[Any, dict[str, Any]]:
            return self.net(inputs["observations"]), {"log_std": self.log_std}

    class Critic(DeterministicMixin, Model):  # type: ignore[misc]
        def __init__(self) -> None:
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device="cpu")
            DeterministicMixin.__init__(self)
            self.net = mlp(n_obs + n_act, 1)

        def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[Any, dict[str, Any]]:
            return self.net(torch.cat([inputs["observations"], inputs["taken_actions"]], dim=1)), {}

    cfg = SAC_CFG(
        gradient_steps=args.gradient_steps,
        batch_size=args.batch,
        learning_rate=1e-3,
        learning_starts=args.learning_starts // args.n_envs,
    )
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    models = {k: Critic() for k in ("critic_1", "critic_2", "target_critic_1", "target_critic_2")}
    agent = SAC(
        models={"policy": Actor(), **models},
        # With replacement: without, skrl draws a permutation of the whole buffer per batch (its cost grows with it).
        memory=RandomMemory(memory_size=1_000_000 // args.n_envs, num_envs=args.n_envs, device="cpu", replacement=True),
        observation_space=obs_space,
        action_space=act_space,
        device="cpu",
        cfg=cfg,
    )
    agent.init()
    agent.enable_training_mode(True)
    update_ms: list[float] = []
    tracked = agent.track_data

    def track(tag: str, value: float) -> None:
        if tag == "Stats / Algorithm update time (ms)":
            update_ms.append(float(value))
        tracked(tag, value)

    agent.track_data = track  # type: ignore[method-assign]

    class Deterministic:
        def predict(self, observation: Any) -> tuple[Any, None]:
            with torch.no_grad():
                obs = torch.as_tensor(np.asarray(observation, dtype=np.float32)).view(1, -1)
                _, outputs = agent.policy.act({"observations": obs}, role="policy")
            return outputs["mean_actions"][0].clamp(-1.0, 1.0).numpy(), None

    obs = torch.from_numpy(reset_batch(args.seed))
    trained, done, step, rows = 0.0, 0, 0, []
    passed = 0
    while trained < args.max_secs:
        t0 = time.perf_counter()
        next_eval = done + args.eval_every
        while done < next_eval:
            agent.pre_interaction(timestep=step, timesteps=1 << 40)
            with torch.no_grad():
                actions, _ = agent.act(obs, None, timestep=step, timesteps=1 << 40)
            nobs, rew, term, trunc, _, _ = step_batch(actions.double().clamp(-1.0, 1.0).numpy())
            nobs_t = torch.from_numpy(nobs)
            agent.record_transition(
                observations=obs, states=None, actions=actions,
                rewards=torch.from_numpy(rew).float().view(-1, 1), next_observations=nobs_t, next_states=None,
                terminated=torch.from_numpy(term).view(-1, 1), truncated=torch.from_numpy(trunc).view(-1, 1),
                infos={}, timestep=step, timesteps=1 << 40,
            )  # fmt: skip
            agent.post_interaction(timestep=step, timesteps=1 << 40)
            obs = nobs_t
            step += 1
            done += args.n_envs
        trained += time.perf_counter() - t0
        passed = hover_passes(Deterministic())
        updates = max(0, step - cfg.learning_starts) * args.gradient_steps
        ms = float(np.mean(update_ms)) if update_ms else float("nan")
        rows.append({"train_secs": trained, "env_steps": done, "updates": updates, "passed": passed, "update_ms": ms})
        print(f"{trained:7.1f} s  {done:>9,} steps  {updates:>7,} updates ({ms:.2f} ms each): {passed}/10 passed")
        if passed == 10:
            break
    result = {"settings": vars(args), "evaluations": rows, "met": passed == 10}
    print("hover milestone: " + (f"{trained:.1f} s of training ({done:,} steps)" if passed == 10 else "not met"))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
