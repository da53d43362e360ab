"""
Constant vs decayed exploration noise for DDPG: OU and Gaussian, on Pendulum-v1 and MountainCarContinuous-v0.

Each configuration trains :class:`sb3_ddpg_ext.DDPG` for a fixed budget on each seed, then evaluates the
deterministic policy on a separate env. The table gives, per env and configuration, the mean and std over seeds of
the final evaluation return, and the per-seed values. The results in ``docs/noise.rst`` come from::

    python benchmarks/experiments/noise_schedules.py \\
        --budget Pendulum-v1=10000 --budget MountainCarContinuous-v0=20000 \\
        --seeds 0 1 2 --configs ou-constant ou-linear gaussian-constant \\
        --output benchmarks/results/noise_schedules.json

Configurations (``--configs``), with ``sigma`` the RL Zoo's ``noise_std`` for the env (Pendulum 0.1, MountainCar
0.5; like the Zoo, ``sigma`` is the OU increment scale, so OU's stationary std is about 1.83 sigma):

* ``ou-constant``: :class:`~sb3_ddpg_ext.noise.OUNoise` (theta 0.15, dt 0.01), no schedule;
* ``ou-linear``: the same, with ``noise_schedule="lin_1_0.1"`` (down to a tenth by the end);
* ``gaussian-constant``: :class:`~sb3_ddpg_ext.noise.GaussianNoise` of std sigma;
* ``gaussian-linear``: the same with ``"lin_1_0.1"``;
* ``ou-exp`` and ``none`` are available too.

The budgets are far below the Zoo's (Pendulum 20k, MountainCar 300k); see the docs for what this can and cannot show.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_BUDGET = {"Pendulum-v1": 10_000, "MountainCarContinuous-v0": 20_000}
# The Zoo's noise_std (hyperparams/ddpg.yml)
SIGMA = {"Pendulum-v1": 0.1, "MountainCarContinuous-v0": 0.5}
# Short-budget settings, the same for every configuration; the Zoo's gamma for Pendulum
ENV_KWARGS: dict[str, dict[str, Any]] = {
    "Pendulum-v1": dict(gamma=0.98),
    "MountainCarContinuous-v0": dict(gamma=0.99),
}
CONFIGS: dict[str, tuple[str | None, str | None]] = {  # name -> (noise type, schedule)
    "ou-constant": ("ornstein-uhlenbeck", None),
    "ou-linear": ("ornstein-uhlenbeck", "lin_1_0.1"),
    "ou-exp": ("ornstein-uhlenbeck", "exp_1_0.05"),
    "gaussian-constant": ("normal", None),
    "gaussian-linear": ("normal", "lin_1_0.1"),
    "none": (None, None),
}
DEFAULT_CONFIGS = ["ou-constant", "ou-linear", "gaussian-constant", "gaussian-linear"]


def run_one(env_id: str, config: str, seed: int, timesteps: int, args: dict[str, Any]) -> dict[str, Any]:
    """Train one model and evaluate it; returns a JSON-able record."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.noise import make_action_noise

    th.set_num_threads(1)
    noise_type, schedule = CONFIGS[config]
    env = gym.make(env_id)
    noise = None if noise_type is None else make_action_noise(noise_type, SIGMA[env_id], env.action_space)
    model = DDPG(
        "MlpPolicy",
        env,
        action_noise=noise,
        noise_schedule=schedule,
        learning_rate=1e-3,
        batch_size=args["batch_size"],
        learning_starts=args["learning_starts"],
        buffer_size=max(timesteps, 1),
        policy_kwargs=dict(net_arch=args["net_arch"]),
        seed=seed,
        verbose=0,
        **ENV_KWARGS.get(env_id, {}),
    )
    start = time.perf_counter()
    model.learn(timesteps)
    train_s = time.perf_counter() - start
    train_returns = [info["r"] for info in model.ep_info_buffer]
    eval_env = Monitor(gym.make(env_id))
    eval_env.reset(seed=10_000 + seed)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=args["eval_episodes"], deterministic=True)
    return {
        "env": env_id,
        "config": config,
        "seed": seed,
        "timesteps": timesteps,
        "eval_mean": float(mean),
        "eval_std": float(std),
        "last_train_returns": [float(r) for r in train_returns[-5:]],
        "final_noise_std": None if noise is None else float(np.mean(noise.current_std)),
        "train_seconds": train_s,
        "steps_per_second": timesteps / train_s,
    }


def machine() -> dict[str, Any]:
    import stable_baselines3
    import torch as th

    try:
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        cpu = platform.processor() or "unknown"
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "torch": th.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "platform": platform.platform(),
    }


def table(results: list[dict[str, Any]]) -> str:
    """The results as a reStructuredText grid table (pasted into docs/noise.rst)."""
    rows = [("env", "config", "steps", "eval return (mean ± std over seeds)", "per seed", "final noise std")]
    keys = sorted({(r["env"], r["config"]) for r in results}, key=lambda k: (k[0], list(CONFIGS).index(k[1])))
    for env_id, config in keys:
        runs = sorted((r for r in results if r["env"] == env_id and r["config"] == config), key=lambda r: r["seed"])
        values = [r["eval_mean"] for r in runs]
        spread = statistics.stdev(values) if len(values) > 1 else 0.0
        noise = runs[0]["final_noise_std"]
        rows.append(
            (
                env_id,
                config,
                str(runs[0]["timesteps"]),
                f"{statistics.mean(values):.1f} ± {spread:.1f}",
                " / ".join(f"{v:.1f}" for v in values),
                "-" if noise is None else f"{noise:.3f}",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    line = "+" + "+".join("-" * (w + 2) for w in widths) + "+"
    head = "+" + "+".join("=" * (w + 2) for w in widths) + "+"
    out = [line]
    for i, row in enumerate(rows):
        out.append("| " + " | ".join(cell.ljust(w) for cell, w in zip(row, widths)) + " |")
        out.append(head if i == 0 else line)
    return "\n".join(out)


def parse_budget(items: list[str] | None) -> dict[str, int]:
    if not items:
        return dict(DEFAULT_BUDGET)
    budget = {}
    for item in items:
        env_id, sep, steps = item.partition("=")
        if not sep or not steps.isdigit():
            raise SystemExit(f"--budget takes ENV=STEPS, got {item!r}")
        budget[env_id] = int(steps)
    return budget


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--budget", action="append", metavar="ENV=STEPS", help=f"training steps per env (default {DEFAULT_BUDGET})"
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--configs", nargs="+", default=DEFAULT_CONFIGS, choices=list(CONFIGS))
    parser.add_argument("--net-arch", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=1, help="runs in parallel (one torch thread each)")
    parser.add_argument("--output", type=Path, help="write all records and the machine to this JSON file")
    args = parser.parse_args(argv)

    budget = parse_budget(args.budget)
    settings = dict(
        net_arch=args.net_arch,
        batch_size=args.batch_size,
        learning_starts=args.learning_starts,
        eval_episodes=args.eval_episodes,
    )
    jobs = [
        (env_id, config, seed, steps)
        for env_id, steps in budget.items()
        for config in args.configs
        for seed in args.seeds
    ]
    print(f"{len(jobs)} runs, settings {settings}", flush=True)
    start = time.perf_counter()
    results = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_one, *job, settings) for job in jobs]
        for future in futures:
            record = future.result()
            results.append(record)
            print(
                f"{record['env']:<26} {record['config']:<18} seed {record['seed']}: eval {record['eval_mean']:8.1f}"
                f"  ({record['steps_per_second']:.0f} steps/s)",
                flush=True,
            )
    wall = time.perf_counter() - start
    print(table(results))
    info = machine()
    print(f"wall time {wall:.0f} s; machine: {info}")
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        payload = {"command": sys.argv, "settings": settings, "machine": info, "wall_seconds": wall, "runs": results}
        args.output.write_text(json.dumps(payload, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
