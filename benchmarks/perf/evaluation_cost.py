"""
What an evaluation of the run protocol costs: :func:`sb3_ddpg_ext.diagnostics.evaluate_with_q` (the deterministic
episodes, the critic's Q at every state for the overestimation bias, the success rate) against SB3's
``evaluate_policy`` (the episodes alone), on the same model and the same evaluation env, interleaved repeats.

    python benchmarks/perf/evaluation_cost.py [--env MountainCarContinuous-v0] [--algo ddpg] [--net-arch 64,64]
        [--episodes 5] [--repeats 3]

Prints env steps per second of each and their ratio (the price of the bias estimate). The model is untrained: on
MountainCarContinuous-v0 its episodes run to the time limit (999 steps), as the evaluations of an unsolved run do,
which is where a grid's evaluations cost most.
"""

import argparse
import time

import torch as th
from sb3_contrib import TQC, CrossQ
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from throughput import cpu_model  # benchmarks/perf/throughput.py, beside this script

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.diagnostics import evaluate_with_q

ALGOS = {"ddpg": DDPG, "td3": TD3, "sac": SAC, "tqc": TQC, "crossq": CrossQ}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--env", default="MountainCarContinuous-v0")
    parser.add_argument("--algo", choices=sorted(ALGOS), default="ddpg")
    parser.add_argument("--net-arch", default="64,64")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.episodes < 1 or args.repeats < 1:
        parser.error("--episodes and --repeats must be at least 1")
    th.set_num_threads(1)
    net_arch = [int(n) for n in args.net_arch.split(",")]
    model = ALGOS[args.algo]("MlpPolicy", make_vec_env(args.env, n_envs=1, seed=0), seed=0,
                             policy_kwargs=dict(net_arch=net_arch))  # fmt: skip
    print(f"machine: {cpu_model()}; {args.env}, {args.algo}, net {net_arch}, {args.episodes} episodes a repeat")
    rates: dict[str, list[float]] = {"evaluate_with_q": [], "evaluate_policy": []}
    for _ in range(args.repeats):
        for name in rates:
            env = make_vec_env(args.env, n_envs=1, seed=1)  # the same episodes for both
            start = time.perf_counter()
            if name == "evaluate_with_q":
                steps = sum(evaluate_with_q(model, env, args.episodes)["lengths"])
            else:
                _, lengths = evaluate_policy(model, env, args.episodes, deterministic=True, return_episode_rewards=True)
                steps = sum(lengths)  # type: ignore[arg-type]
            rates[name].append(steps / (time.perf_counter() - start))
    best = {name: max(values) for name, values in rates.items()}
    for name, values in rates.items():
        print(f"{name:16s} {best[name]:8.0f} env steps/s (best of {args.repeats}; all: "
              f"{', '.join(f'{v:.0f}' for v in values)})")  # fmt: skip
    print(f"ratio evaluate_policy / evaluate_with_q: {best['evaluate_policy'] / best['evaluate_with_q']:.2f}")


if __name__ == "__main__":
    main()
