"""
Our search (``sb3-ddpg-ext tune``) against the RL Zoo's default DDPG settings on Pendulum-v1, at a fixed budget.

1. **Zoo**: the Pendulum-v1 entry of rl_zoo3's ``hyperparams/ddpg.yml`` (installed with rl_zoo3; read by the
   package's safe reader), trained by :class:`sb3_ddpg_ext.DDPG` with ``n_timesteps`` set to the budget. The Zoo
   starts learning after half its budget (10000 of 20000 steps); at another budget ``learning_starts`` keeps that
   ratio (exactly the Zoo's value at 20000), so that the entry trains at all below 10000 steps.
2. **Tuned**: a search of ``--n-trials`` trials of ``--trial-timesteps`` steps each (seed 0, the package's default
   space narrowed by ``--space`` or the small space below) from the package's Pendulum-v1 entry; its best entry is
   then trained with ``n_timesteps`` set to the budget.

Both are trained on seeds ``--seeds`` (not the search's seed 0) and evaluated at the end with deterministic actions
over ``--n-eval-episodes`` episodes on the run's separate evaluation env. The table gives each seed's return, their
mean and std, the training time, and the search's own cost in env steps (the tuned column spends it on top of the
budget). The numbers in ``docs/tuning.rst`` come from (about 3 and 8 minutes on 2 busy cores)::

    python benchmarks/experiments/tuning_vs_zoo.py --budget 5000 --seeds 1 2 3 --n-trials 6 --trial-timesteps 2000
    python benchmarks/experiments/tuning_vs_zoo.py --budget 5000 --seeds 1 2 3 --n-trials 10 --trial-timesteps 5000
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

#: The default space, narrowed to what a few minutes of 2 CPU cores can search: a [64, 64] network (about 2.5x
#: faster on CPU than the Zoo's [400, 300], and what the package's tuned Pendulum-v1 entry uses), smaller batches,
#: learning starting within a short trial. Everything else (learning rates, tau, gamma, train_freq, weight decay,
#: the noise's type, scale and schedule) is searched over the default ranges.
SMALL_SPACE = """\
net_arch: {choices: [[64, 64]]}
batch_size: {choices: [64, 128, 256]}
learning_starts: {choices: [100, 1000]}
buffer_size: {choices: [100000]}
"""


def zoo_entry_file() -> Path:
    """:return: rl_zoo3's ``hyperparams/ddpg.yml``"""
    import rl_zoo3

    return Path(rl_zoo3.__file__).parent / "hyperparams" / "ddpg.yml"


def train_over_seeds(config, seeds, n_eval_episodes, folder: Path) -> tuple[list[float], float]:
    """:return: each seed's final evaluation return, and the seconds the runs took"""
    from sb3_ddpg_ext.run.training import train_and_save

    returns, start = [], time.perf_counter()
    for seed in seeds:
        result = train_and_save(
            config, folder / f"seed{seed}", seed=seed, n_eval_episodes=n_eval_episodes, progress_bar=False
        )
        returns.append(result.mean_return)
        print(f"  seed {seed}: {result.mean_return:.1f}", flush=True)
    return returns, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=int, default=20_000, help="training steps of each final run (Zoo: 20000)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--n-trials", type=int, default=6)
    parser.add_argument("--trial-timesteps", type=int, default=3000)
    parser.add_argument("--sampler", default="tpe", choices=("tpe", "random", "cmaes"))
    parser.add_argument("--n-eval-episodes", type=int, default=10)
    parser.add_argument("--space", default=None, help="space file (default: the small space in this script)")
    parser.add_argument("--output", default=None, help="folder of the runs and the study (default: a temporary one)")
    args = parser.parse_args(argv)

    import torch as th

    # the CPU's name, from the perf probes' helper (benchmarks/perf/throughput.py; this script is in experiments/)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perf"))
    from throughput import cpu_model

    from sb3_ddpg_ext.config import read_hyperparams
    from sb3_ddpg_ext.tuning import TuneSettings, tune

    th.set_num_threads(1)
    output = Path(args.output or tempfile.mkdtemp(prefix="tuning_vs_zoo_"))
    output.mkdir(parents=True, exist_ok=True)
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, torch {th.__version__} (1 thread); output {output}")

    # 1. The Zoo's settings at the budget
    zoo_file = zoo_entry_file()
    zoo = read_hyperparams("Pendulum-v1", zoo_file)
    starts = round(int(zoo.hyperparams["learning_starts"]) * args.budget / int(zoo.hyperparams["n_timesteps"]))
    zoo = zoo.with_overrides({"n_timesteps": args.budget, "learning_starts": starts})
    print(f"Zoo entry ({zoo_file}) at {args.budget} steps, learning_starts {starts}:", flush=True)
    zoo_returns, zoo_seconds = train_over_seeds(zoo, args.seeds, args.n_eval_episodes, output / "zoo")

    # 2. Our search, then its best entry at the budget
    space = args.space
    if space is None:
        space = str(output / "space.yml")
        Path(space).write_text(SMALL_SPACE)
    settings = TuneSettings(
        env_id="Pendulum-v1",
        n_trials=args.n_trials,
        n_timesteps=args.trial_timesteps,
        space=space,
        output_dir=str(output / "tune"),
        sampler=args.sampler,
        pruner="median",
        eval_freq=max(1, args.trial_timesteps // 3),
        n_eval_episodes=3,
        seed=0,
        device="cpu",
    )
    print(f"Search: {args.n_trials} trials of {args.trial_timesteps} steps ({args.sampler}, median pruner)", flush=True)
    start = time.perf_counter()
    result = tune(settings, progress=False)
    search_seconds = time.perf_counter() - start
    if "best" not in result.files:
        print("the search found no complete trial", file=sys.stderr)
        return 1
    print(f"  best trial {result.best_number}: {result.best_value:.1f} ({result.states})")
    tuned = read_hyperparams("Pendulum-v1", result.files["best"]).with_overrides({"n_timesteps": args.budget})
    print(f"Best entry ({result.files['best']}) at {args.budget} steps:", flush=True)
    tuned_returns, tuned_seconds = train_over_seeds(tuned, args.seeds, args.n_eval_episodes, output / "tuned")

    def stats(values: list[float]) -> str:
        std = statistics.stdev(values) if len(values) > 1 else 0.0
        return f"{statistics.mean(values):.1f} +/- {std:.1f}"

    search_steps = args.n_trials * args.trial_timesteps  # at most: pruned trials stop earlier
    print()
    print(f"Pendulum-v1, {args.budget} steps per run, seeds {args.seeds}, {args.n_eval_episodes} eval episodes")
    print("setting | " + " | ".join(f"seed {s}" for s in args.seeds) + " | mean +/- std | train s | search")
    print(
        "Zoo ddpg.yml | "
        + " | ".join(f"{r:.1f}" for r in zoo_returns)
        + f" | {stats(zoo_returns)} | {zoo_seconds:.0f} | none"
    )
    print(
        "tuned (ours) | "
        + " | ".join(f"{r:.1f}" for r in tuned_returns)
        + f" | {stats(tuned_returns)} | {tuned_seconds:.0f} | <= {search_steps} steps, {search_seconds:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
