"""
``sb3-ddpg-ext compare --env ENV [ENV ...] --presets ddpg-ext,zoo-ddpg,td3,sac --seeds 5 --n-timesteps STEPS
--eval-freq K --output DIR``: run every (method, env, seed) on the distributed engine and write the report
(:func:`sb3_ddpg_ext.compare.run_comparison`).
"""

import argparse
import sys
from typing import Any

import yaml

from sb3_ddpg_ext.cli.args import n_jobs, non_negative_int, num_threads, positive_int, study_name
from sb3_ddpg_ext.compare import GridError, build_grid, list_methods, run_comparison
from sb3_ddpg_ext.compare.methods import is_method
from sb3_ddpg_ext.compare.thresholds import parse_threshold
from sb3_ddpg_ext.compare.verdicts import DEFAULT_LAST_K
from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS
from sb3_ddpg_ext.distributed.workers import plan_workers


def _override(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"cannot read the value of {key!r} as YAML: {value!r}") from None


def _methods(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if not is_method(name)]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown preset(s) {', '.join(unknown) or repr(text)}: expected a comma-separated list of "
            f"{', '.join(list_methods())} (or METHOD@VARIANT with --variants FILE)"
        )
    return list(dict.fromkeys(names))


def _threshold(text: str) -> tuple[str, float]:
    try:
        return parse_threshold(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _margin(text: str) -> tuple[str, float]:
    env_id, value = _threshold(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"the margin of {env_id!r} must be positive, got {value:g}")
    return env_id, value


def _compare(args: argparse.Namespace) -> int:
    for flag, given in (("--threshold", args.threshold), ("--margin", args.margin)):
        stray = sorted({env_id for env_id, _ in given} - set(args.env))
        if stray:  # a typo would otherwise be ignored silently
            print(
                f"error: {flag} names {', '.join(stray)}, which is not in --env ({', '.join(args.env)})",
                file=sys.stderr,
            )
            return 2
    try:
        cells = build_grid(
            args.env,
            args.presets,
            args.seeds,
            args.n_timesteps,
            args.eval_freq,
            args.n_eval_episodes,
            hyperparams=args.hyperparams,
            overrides=dict(args.override) or None,
            variants=args.variants,
        )
        plan = plan_workers(args.n_jobs, args.num_threads, n_runs=len(cells))
        if not args.report_only:
            print(f"Workers: {plan.message}", flush=True)
        result = run_comparison(
            cells,
            args.output,
            storage=args.storage,
            n_jobs=0 if args.report_only else plan.n_jobs,
            num_threads=plan.n_threads,
            study_name=args.study_name,
            progress=not args.no_progress,
            reps=args.bootstrap_reps,
            bootstrap_seed=args.bootstrap_seed,
            heartbeat_interval=args.heartbeat_interval,
            grace_period=args.grace_period,
            run=not args.report_only,
            save_models=args.save_models,
            thresholds=dict(args.threshold) or None,
            last_k=args.final_evals,
            margins=dict(args.margin) or None,
        )
    except GridError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"Report: {result.files['report']} ({', '.join(sorted(str(p.name) for p in result.files.values()))})")
    unfinished = [key for key, state in result.states.items() if state != "done"]
    if unfinished and not args.report_only:
        print(f"{len(unfinished)} run(s) did not finish: {', '.join(unfinished)}; rerun the command", file=sys.stderr)
        return 1
    return 0


def add_parser(sub: Any) -> None:
    """:param sub: the ``sb3-ddpg-ext`` subparsers"""
    parser = sub.add_parser(
        "compare",
        help="run methods side by side over envs and seeds, and report tables (IQM, CIs) and plots",
        description="Every (method, env, seed) is one run on the build path, evaluated deterministically on its own "
        "env every --eval-freq steps, with the critic's overestimation bias; the runs are trials of one Optuna "
        "study (embedded SQLite file in --output by default): rerun the command to resume after a crash or to add "
        "seeds, methods or envs. Methods: ddpg-ext (our DDPG with the env's entry of --hyperparams), the presets, "
        "zoo-ddpg/zoo-td3/zoo-sac (SB3's algorithm with the RL Zoo's own entry).",
    )
    parser.add_argument("--env", nargs="+", required=True, metavar="ENV", help="Gymnasium environment ids")
    parser.add_argument(
        "--presets", type=_methods, required=True, metavar="LIST", help=f"comma-separated: {', '.join(list_methods())}"
    )
    parser.add_argument(
        "--hyperparams", default=None, metavar="FILE", help=f"our Zoo-format YAML file (default: {DEFAULT_HYPERPARAMS})"
    )
    parser.add_argument("--seeds", type=positive_int, default=5, help="seeds 0 .. N-1 for every method (default: 5)")
    parser.add_argument(
        "--n-timesteps", type=positive_int, nargs="+", required=True, metavar="STEPS",
        help="training steps of every run: one value, or one per env in --env's order",
    )  # fmt: skip
    parser.add_argument(
        "--eval-freq", type=positive_int, nargs="+", required=True, metavar="K",
        help="evaluate every K env steps (and at the end): one value, or one per env",
    )  # fmt: skip
    parser.add_argument(
        "--n-eval-episodes", type=positive_int, default=10, help="episodes per evaluation (default: 10)"
    )
    parser.add_argument(
        "--override", type=_override, action="append", default=[], metavar="KEY=VALUE",
        help="replace a key of every method's entry (YAML value, file form), e.g. "
        "'policy_kwargs=dict(net_arch=[64, 64])'; repeatable",
    )  # fmt: skip
    parser.add_argument(
        "--storage", default=None, metavar="URL",
        help="Optuna storage: sqlite:///FILE, postgresql://USER@HOST:PORT/DB, mysql://... (default: OUTPUT/study.db)",
    )  # fmt: skip
    parser.add_argument(
        "--study-name", type=study_name, default="compare", help="the study: letters, digits, . _ - (default: compare)"
    )
    parser.add_argument(
        "--n-jobs", type=n_jobs, default=None,
        help="worker processes here, at most 2 per core (default: one per core available, at most 8 and the runs)",
    )  # fmt: skip
    parser.add_argument(
        "--num-threads", type=num_threads, default=None,
        help="PyTorch threads of each worker, at most the cores (default: 1, see docs/performance; -1: PyTorch's "
        "default)",
    )  # fmt: skip
    parser.add_argument("--output", required=True, metavar="DIR", help="output folder: runs, study.db and the report")
    parser.add_argument("--bootstrap-reps", type=positive_int, default=2000, help="bootstrap replications (2000)")
    parser.add_argument("--bootstrap-seed", type=non_negative_int, default=0, help="seed of the bootstrap (0)")
    parser.add_argument("--heartbeat-interval", type=positive_int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--grace-period", type=positive_int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--report-only", action="store_true", help="run nothing: write the report of the study")
    parser.add_argument(
        "--variants", default=None, metavar="FILE",
        help="YAML file of method variants {NAME: {key: value}}: METHOD@NAME in --presets is METHOD with those keys",
    )  # fmt: skip
    parser.add_argument("--save-models", action="store_true", help="keep each run's final model.zip in its run folder")
    parser.add_argument(
        "--threshold", type=_threshold, action="append", default=[], metavar="ENV=VALUE",
        help="return threshold of the time-to-threshold column (default: gymnasium's reward_threshold, Pendulum-v1 "
        "-200); repeatable",
    )  # fmt: skip
    parser.add_argument(
        "--final-evals", type=positive_int, default=DEFAULT_LAST_K, metavar="K",
        help=f"a run's final score is the mean of its last K evaluations (default: {DEFAULT_LAST_K}; see docs/compare)",
    )  # fmt: skip
    parser.add_argument(
        "--margin", type=_margin, action="append", default=[], metavar="ENV=M",
        help="equivalence margin of the final score on ENV, in its units (default: 2%% of the distance from a random "
        "policy's return to the threshold, where both are known; see docs/compare); repeatable",
    )  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="no progress bar nor run lines")
    parser.set_defaults(func=_compare)
