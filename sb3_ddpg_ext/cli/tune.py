"""
``sb3-ddpg-ext tune --env Pendulum-v1 --n-trials 20 --n-timesteps 20000``: an Optuna search of DDPG's
hyperparameters (:func:`sb3_ddpg_ext.tuning.tune`), embedded in the output folder by default, on many machines with
``--storage postgresql://...``; re-running the command resumes the study to ``--n-trials``.
"""

import argparse
from typing import Any

from sb3_ddpg_ext.cli.args import n_jobs, non_negative_int, num_threads, positive_int, study_name
from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS
from sb3_ddpg_ext.tuning.settings import (
    AGGREGATES,
    DEFAULT_FINAL_SEEDS,
    DEFAULT_SEEDS_PER_TRIAL,
    FINAL_SEED_BASE,
    MAX_SEEDS,
)


def _seeds(minimum: int) -> Any:
    """:return: the argparse type of a count of seeds, from ``minimum`` to :data:`MAX_SEEDS` (each a full run)"""

    def parse(text: str) -> int:
        value = positive_int(text) if minimum == 1 else non_negative_int(text)
        if value > MAX_SEEDS:
            raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds (each is a full training run), got {value}")
        return value

    return parse


def _tune(args: argparse.Namespace) -> int:
    from sb3_ddpg_ext.distributed.workers import plan_workers
    from sb3_ddpg_ext.tuning import TuneSettings, tune

    plan = plan_workers(args.n_jobs, args.num_threads, n_runs=args.n_trials)
    settings = TuneSettings(
        env_id=args.env,
        n_trials=args.n_trials,
        n_timesteps=args.n_timesteps,
        hyperparams=args.hyperparams,
        space=args.space,
        storage=args.storage,
        study_name=args.study_name,
        output_dir=args.output or f"logs/tune/{args.study_name or 'ddpg_ext-' + args.env}",
        n_jobs=plan.n_jobs,
        num_threads=plan.n_threads,
        sampler=args.sampler,
        pruner=args.pruner,
        eval_freq=args.eval_freq,
        n_eval_episodes=args.n_eval_episodes,
        seed=args.seed,
        device=args.device,
        heartbeat_interval=args.heartbeat_interval,
        grace_period=args.grace_period,
        seeds_per_trial=args.seeds_per_trial,
        trial_aggregate=args.trial_aggregate,
        final_seeds=args.final_seeds,
        final_candidates=args.final_candidates,
        fit_space=not args.no_fit_space,
    )
    print(f"Workers: {plan.message}", flush=True)
    result = tune(settings, progress=not args.no_progress_bar)
    states = ", ".join(f"{n} {state.lower()}" for state, n in sorted(result.states.items()))
    print(f"Study {result.study_name!r}: {result.n_counted}/{args.n_trials} trials counted ({states})")
    if result.best_value is not None:
        chosen = result.held_out is not None and "candidates" in result.held_out
        label = "Chosen by the held-out check" if chosen else "Best"
        print(f"{label}: trial {result.best_number}, search value {result.best_value:.2f}, {result.best_params}")
    if result.held_out is not None:
        held = result.held_out
        mean, iqm = held["mean"], held["iqm"]
        print(
            f"Held-out check on seeds {held['seeds'][0]}..{held['seeds'][-1]}: mean {mean[0]:.2f} "
            f"[{mean[1]:.2f}, {mean[2]:.2f}], IQM {iqm[0]:.2f} [{iqm[1]:.2f}, {iqm[2]:.2f}] (written as tuned)"
        )
        for candidate in held.get("candidates", []):
            point = candidate["mean"][0]
            mark = "chosen" if candidate["trial"] == held["trial"] else "not chosen"
            print(
                f"  candidate trial {candidate['trial']}: search value {candidate['search_value']:.2f}, held-out "
                f"mean {point:.2f}, {candidate['diverged']} diverged ({mark})"
            )
    for name, path in result.files.items():
        print(f"  {name}: {path}")
    for message in result.messages:
        print(f"  {message}")
    return 0


def add_parser(sub: Any) -> None:
    """:param sub: the ``sb3-ddpg-ext`` subparsers"""
    from sb3_ddpg_ext.cli.args import device

    tune = sub.add_parser(
        "tune",
        help="search DDPG's hyperparameters with Optuna, write the best entry, a CSV and plots",
        description="Search DDPG's hyperparameters with Optuna, each trial starting from the env's entry of a "
        "Zoo-format file and trained on the package's build path with periodic evaluation and pruning. Re-running "
        "the command resumes the study to --n-trials (the total for the study). Many machines: the same command "
        "with the same --storage URL and --study-name on each.",
    )
    tune.add_argument("--env", required=True, help="Gymnasium environment id")
    tune.add_argument("--n-trials", type=positive_int, required=True, help="trials for the study in total")
    tune.add_argument("--n-timesteps", type=positive_int, required=True, help="training steps of each trial")
    tune.add_argument(
        "--hyperparams",
        default=None,
        metavar="FILE",
        help=f"Zoo-format YAML file whose env entry trials start from (default: {DEFAULT_HYPERPARAMS})",
    )
    tune.add_argument(
        "--space", default=None, metavar="FILE", help="YAML file narrowing or widening the search space (docs/tuning)"
    )
    tune.add_argument(
        "--storage",
        default=None,
        metavar="URL",
        help="Optuna storage: postgresql://USER@HOST:PORT/DB, mysql://... or sqlite:///FILE (default: OUTPUT/study.db)",
    )
    tune.add_argument(
        "--study-name", type=study_name, default=None, help="the study: letters, digits, . _ - (default: ddpg_ext-ENV)"
    )
    tune.add_argument(
        "--n-jobs",
        type=n_jobs,
        default=None,
        help="worker processes on this machine, at most 2 per core (default: one per core available, at most 8 and "
        "--n-trials)",
    )
    tune.add_argument(
        "--num-threads",
        type=num_threads,
        default=None,
        help="PyTorch threads of each worker, at most the cores (default: 1, see docs/performance; -1: PyTorch's "
        "default)",
    )
    tune.add_argument("--sampler", choices=("tpe", "random", "cmaes"), default="tpe", help="default: tpe")
    tune.add_argument(
        "--pruner", choices=("median", "halving", "hyperband", "none"), default="median", help="default: median"
    )
    tune.add_argument(
        "--eval-freq", type=positive_int, default=None, help="evaluate every N steps (default: n_timesteps / 5)"
    )
    tune.add_argument("--n-eval-episodes", type=positive_int, default=5, help="episodes per evaluation (default: 5)")
    tune.add_argument("--seed", type=non_negative_int, default=0, help="first seed of every trial's runs (default: 0)")
    tune.add_argument(
        "--seeds-per-trial", type=_seeds(1), default=DEFAULT_SEEDS_PER_TRIAL,
        help="seeds each trial trains on, SEED, SEED+1, ..., each its own run, one after the other in the trial's "
        f"worker; pruning follows the first seed's curve (default: %(default)s; 1: a single-seed search; at most "
        f"{MAX_SEEDS})",
    )  # fmt: skip
    tune.add_argument(
        "--trial-aggregate", choices=AGGREGATES, default="mean",
        help="a trial's value over its seeds' final returns (default: mean; iqm equals the mean below 4 seeds)",
    )  # fmt: skip
    tune.add_argument(
        "--final-seeds", type=_seeds(0), default=DEFAULT_FINAL_SEEDS,
        help=f"retrain the best entry on this many seeds the search never used ({FINAL_SEED_BASE}, ...) and write "
        f"that held-out result in best_hyperparams.yml as tuned (default: %(default)s; 0: no check, 'searched'; at "
        f"most {MAX_SEEDS})",
    )  # fmt: skip
    tune.add_argument(
        "--final-candidates", type=positive_int, default=1,
        help="give the final check to this many of the best trials and write the one with the best held-out result "
        "(its choice noted in best_hyperparams.yml and final_check.json; default: 1, the best trial only)",
    )  # fmt: skip
    tune.add_argument(
        "--no-fit-space", action="store_true",
        help="do not fit the default space's learning_starts and buffer_size choices to --n-timesteps",
    )  # fmt: skip
    tune.add_argument("--output", default=None, metavar="DIR", help="output folder (default: logs/tune/STUDY_NAME)")
    tune.add_argument("--device", type=device, default="auto", help="PyTorch device of the trials (default: auto)")
    tune.add_argument(
        "--heartbeat-interval", type=positive_int, default=10, help="seconds between a trial's heartbeats (default: 10)"
    )
    tune.add_argument(
        "--grace-period",
        type=positive_int,
        default=30,
        help="seconds without a heartbeat after which a trial's worker counts as dead (default: 30)",
    )
    tune.add_argument("--no-progress-bar", action="store_true", help="do not show the progress bar")
    tune.set_defaults(func=_tune)
