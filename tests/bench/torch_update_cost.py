"""What one gradient update costs in torch for the fast backend's tiny networks: ``OPENBLAS_NUM_THREADS=1 python
tests/bench/torch_update_cost.py``.

Two updates, written out in plain torch on one thread (CPU) so that nothing but torch is timed:

- a PPO minibatch update as the fast backend takes it (``quadgym.train.fast.FastPPO``'s defaults): policy and value
  networks of two hidden layers of 64 (tanh) on Track-v0's observation size, a Gaussian log-likelihood, the
  clipped surrogate and the value loss, backward, gradient-norm clipping and an Adam step, on ``--ppo-batch`` rows
  (2,048: a minibatch of the default 256 envs × 32 steps / 4), eager and under ``torch.compile`` (its first calls,
  the compilation, timed apart);
- a SAC update as RLtools' Learning to Fly shapes it (actor and two critics of 64×64 ReLU, target critics, an
  entropy temperature; three Adam steps and a Polyak average), eager, on replay batches of 64, 256 and 1,024.

Prints the mean time per update over ``--repeats`` updates after a warm-up, and the compile time. ``--profile``
also prints where the eager PPO update's time goes (torch's profiler, by operator) and the rate of a bare matrix
product of the update's largest shape (2,048 × 64 by 64 × 64) on the same thread.
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Callable

import torch

OBS, ACT = 21, 4  # Track-v0's observation and action sizes (thrust_accel)


def mlp(inputs: int, out: int, act: type[torch.nn.Module]) -> torch.nn.Sequential:
    """Two hidden layers of 64."""
    return torch.nn.Sequential(
        torch.nn.Linear(inputs, 64), act(), torch.nn.Linear(64, 64), act(), torch.nn.Linear(64, out)
    )


def ppo_update(batch: int, compiled: bool) -> Callable[[], None]:
    """One PPO minibatch update (closure), its loss under ``torch.compile`` when ``compiled``."""
    pi, v = mlp(OBS, ACT, torch.nn.Tanh), mlp(OBS, 1, torch.nn.Tanh)
    log_std = torch.nn.Parameter(torch.full((ACT,), -0.5))
    params = [*pi.parameters(), *v.parameters(), log_std]
    opt = torch.optim.Adam(params, lr=1e-3)
    obs, act = torch.randn(batch, OBS), torch.randn(batch, ACT)
    old_logp, adv, ret = torch.randn(batch), torch.randn(batch), torch.randn(batch)

    def loss() -> torch.Tensor:
        mean = pi(obs)
        logp = (-((act - mean) ** 2) / (2 * log_std.exp() ** 2) - log_std - 0.9189385).sum(-1)
        ratio = (logp - old_logp).exp()
        surrogate = torch.min(adv * ratio, adv * ratio.clamp(0.8, 1.2)).mean()
        return -surrogate + ((v(obs).squeeze(-1) - ret) ** 2).mean()

    f = torch.compile(loss) if compiled else loss

    def step() -> None:
        opt.zero_grad(set_to_none=True)
        f().backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()

    return step


def sac_update(batch: int) -> Callable[[], None]:
    """One SAC update (closure): critics, actor, temperature, Polyak."""
    actor = mlp(OBS, 2 * ACT, torch.nn.ReLU)
    q1, q2 = mlp(OBS + ACT, 1, torch.nn.ReLU), mlp(OBS + ACT, 1, torch.nn.ReLU)
    t1, t2 = copy.deepcopy(q1), copy.deepcopy(q2)
    log_alpha = torch.zeros(1, requires_grad=True)
    opt_actor = torch.optim.Adam(actor.parameters(), 1e-3)
    opt_q = torch.optim.Adam([*q1.parameters(), *q2.parameters()], 1e-3)
    opt_alpha = torch.optim.Adam([log_alpha], 1e-3)
    obs, nobs = torch.randn(batch, OBS), torch.randn(batch, OBS)
    act, rew, done = torch.rand(batch, ACT) * 2 - 1, torch.randn(batch, 1), torch.zeros(batch, 1)
    pairs = list(zip([*q1.parameters(), *q2.parameters()], [*t1.parameters(), *t2.parameters()], strict=True))

    def sample(o: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = actor(o).chunk(2, -1)
        log_std = log_std.clamp(-5, 2)
        u = mean + log_std.exp() * torch.randn_like(mean)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.9189385).sum(-1, keepdim=True)
        return a, logp - torch.log(1 - a * a + 1e-6).sum(-1, keepdim=True)

    def step() -> None:
        with torch.no_grad():
            na, nlogp = sample(nobs)
            x = torch.cat([nobs, na], -1)
            target = rew + 0.99 * (1 - done) * (torch.min(t1(x), t2(x)) - log_alpha.exp() * nlogp)
        x = torch.cat([obs, act], -1)
        loss_q = ((q1(x) - target) ** 2).mean() + ((q2(x) - target) ** 2).mean()
        opt_q.zero_grad()
        loss_q.backward()
        opt_q.step()
        a, logp = sample(obs)
        x = torch.cat([obs, a], -1)
        loss_actor = (log_alpha.exp().detach() * logp - torch.min(q1(x), q2(x))).mean()
        opt_actor.zero_grad()
        loss_actor.backward()
        opt_actor.step()
        loss_alpha = -(log_alpha * (logp.detach() + ACT)).mean()
        opt_alpha.zero_grad()
        loss_alpha.backward()
        opt_alpha.step()
        with torch.no_grad():
            for p, tp in pairs:
                tp.mul_(0.995).add_(p, alpha=0.005)

    return step


def timed(step: Callable[[], None], warmup: int, repeats: int) -> tuple[float, float]:
    """(seconds of the ``warmup`` first calls, mean ms per call after them)."""
    t0 = time.perf_counter()
    for _ in range(warmup):
        step()
    t1 = time.perf_counter()
    for _ in range(repeats):
        step()
    return t1 - t0, 1e3 * (time.perf_counter() - t1) / repeats


def profile(batch: int) -> None:
    """The eager PPO update by operator (self CPU time, the top 8) and a bare matrix product's rate."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    step = ppo_update(batch, False)
    timed(step, 20, 1)
    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(50):
            step()
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events)
    print(f"PPO minibatch update by operator (50 updates, {total / 50 / 1e3:.2f} ms each):")
    for e in events[:8]:
        print(f"  {e.key:<32} {100 * e.self_cpu_time_total / total:5.1f} %  {e.self_cpu_time_total / 50 / 1e3:.3f} ms")
    a, b = torch.randn(batch, 64), torch.randn(64, 64)
    _, ms = timed(lambda: a @ b, 20, 2000)
    rate = 2 * batch * 64 * 64 / ms / 1e6
    print(f"bare matrix product {batch:,} x 64 by 64 x 64: {ms * 1e3:.1f} us, {rate:.0f} GFLOP/s")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ppo-batch", type=int, default=2048)
    p.add_argument("--repeats", type=int, default=300)
    p.add_argument("--no-compile", action="store_true", help="skip torch.compile (its first call takes ~25 s)")
    p.add_argument("--profile", action="store_true", help="break the eager PPO update down by operator")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, 1 thread")
    if args.profile:
        profile(args.ppo_batch)
    for compiled in (False, True) if not args.no_compile else (False,):
        first, ms = timed(ppo_update(args.ppo_batch, compiled), 5, args.repeats)
        label = "torch.compile" if compiled else "eager"
        print(f"PPO minibatch of {args.ppo_batch:,} ({label}): {ms:.3f} ms per update; first 5 calls {first:.2f} s")
    for batch in (64, 256, 1024):
        _, ms = timed(sac_update(batch), 10, args.repeats)
        print(f"SAC update, replay batch {batch:,} (eager): {ms:.3f} ms per update")


if __name__ == "__main__":
    main()
