"""Train PPO with RLlib on a local two-node Ray cluster, each EnvRunner stepping a native quadgym batch.

    python py-bindings/examples/ray_local_cluster.py                  # 20 iterations
    python py-bindings/examples/ray_local_cluster.py --iterations 1   # a smoke run (the test suite's)

On a real cluster, start Ray on the machines (``ray start --head`` and ``ray start --address=HEAD:6379``) and use
``quadgym-compare --backend rllib --address auto``. Needs the ``rllib`` extra. The cluster here is two Ray nodes
on loopback (``ray.cluster_utils.Cluster``); nothing of it is left running afterwards.
"""

from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    """Trains and returns the env steps sampled."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--iterations", type=int, default=20)
    args = p.parse_args(argv)

    import ray
    from quadgym.train.rllib import RllibPolicy, algorithm_config
    from ray.cluster_utils import Cluster

    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False},
    )
    try:
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
        ray.init(address=cluster.address, log_to_driver=False)
        config = algorithm_config(
            "ppo",
            "quadgym/Track-v0",
            env_runners=2,
            envs_per_runner=16,
            rollout_steps=16,
            seed=0,
            env_kwargs={"action_mode": "thrust_accel"},
        )
        algo = config.build_algo()
        try:
            for i in range(args.iterations):
                result = algo.train()
                steps = int(result["env_runners"]["num_env_steps_sampled_lifetime"])
                print(f"iteration {i + 1}: {steps:,} env steps sampled")
            policy = RllibPolicy(algo.get_module())
            print("a policy:", type(policy).__name__)
        finally:
            algo.stop()
    finally:
        ray.shutdown()
        cluster.shutdown()
    return steps


if __name__ == "__main__":
    main()
