"""
The ``sb3-ddpg-ext`` command: a thin layer over the package's functions.

``sb3-ddpg-ext train --env Pendulum-v1`` trains DDPG from the env's entry of ``hyperparams/ddpg_ext.yml`` (read by
the safe reader, :mod:`sb3_ddpg_ext.config`), shows a progress bar, logs to TensorBoard and csv, saves the model
with its resolved hyperparameters and prints the final evaluation. ``sb3-ddpg-ext zoo ...`` is
``python -m sb3_ddpg_ext.zoo ...`` (the RL Zoo's scripts with ``ddpg_ext`` registered).
"""

import argparse
import glob
import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import stable_baselines3
import torch as th
import yaml
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize, sync_envs_normalization

from sb3_ddpg_ext import __version__
from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS, HyperparamsError, ZooConfig, read_hyperparams
from sb3_ddpg_ext.presets import apply_preset, list_presets

#: The final evaluation's env is seeded with the run's seed plus this (apart from the training envs' seeds).
EVAL_SEED_OFFSET = 10_000


@dataclass
class TrainResult:
    """
    What :func:`train_and_save` wrote and measured.

    :param run_dir: the run's folder
    :param model_path: the saved model (``model.zip``)
    :param mean_return: mean return of the final evaluation (deterministic actions)
    :param std_return: its standard deviation over episodes
    :param n_eval_episodes: episodes of the final evaluation
    :param eval_seed: seed of the final evaluation's env
    """

    run_dir: Path
    model_path: Path
    mean_return: float
    std_return: float
    n_eval_episodes: int
    eval_seed: int


def next_run_dir(folder: "str | os.PathLike[str]", env_id: str) -> Path:
    """
    ``folder/<env_id>_<n>`` with ``n`` one more than the largest there, the RL Zoo's naming (so that its plotting
    scripts find our runs).

    :param folder: the algorithm's log folder, e.g. ``logs/ddpg_ext``
    :param env_id: the env
    :return: the new run's folder (not created)
    """
    largest = 0
    for path in glob.glob(os.path.join(glob.escape(str(folder)), glob.escape(env_id) + "_[0-9]*")):
        suffix = path.rsplit("_", 1)[-1]
        if suffix.isdigit() and path[: -len(suffix) - 1].endswith(env_id):
            largest = max(largest, int(suffix))
    return Path(folder) / f"{env_id}_{largest + 1}"


def train_and_save(
    config: ZooConfig,
    run_dir: "str | os.PathLike[str]",
    seed: int = 0,
    eval_freq: int = -1,
    n_eval_episodes: int = 10,
    verbose: int = 0,
    device: str = "auto",
    progress_bar: bool = True,
    extra_info: dict[str, Any] | None = None,
) -> TrainResult:
    """
    Train from a config, save the model and its hyperparameters, evaluate it.

    Writes to ``run_dir``: ``model.zip``; ``hyperparams.yml`` (the resolved entry in the Zoo's format,
    ``{env_id: {...}}``: ``--hyperparams run_dir/hyperparams.yml`` trains it again); ``run.yml`` (seed, budget,
    source, versions, the final evaluation); ``vecnormalize.pkl`` with normalisation; the Monitor's
    ``0.monitor.csv``, SB3's ``progress.csv`` and TensorBoard event files; with ``eval_freq`` > 0,
    ``evaluations.npz`` and ``best_model.zip``.

    :param config: the checked entry (:func:`sb3_ddpg_ext.config.read_hyperparams`)
    :param run_dir: the run's folder (created)
    :param seed: seed of the model and the training envs
    :param eval_freq: evaluate every this many steps during training (<= 0: only at the end)
    :param n_eval_episodes: episodes of each evaluation
    :param verbose: SB3's verbosity (1 also logs to stdout)
    :param device: PyTorch device
    :param progress_bar: show a progress bar
    :param extra_info: more to record in ``run.yml``
    :return: what was written and measured
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "hyperparams.yml").write_text(config.to_yaml())
    env = config.make_env(seed=seed, monitor_dir=str(run_dir))
    model = config.make_model(env, seed=seed, verbose=verbose, device=device)
    model.set_logger(configure(str(run_dir), ["stdout", "csv", "tensorboard"] if verbose else ["csv", "tensorboard"]))
    eval_seed = seed + EVAL_SEED_OFFSET
    callbacks = config.make_callbacks()
    if eval_freq > 0:
        callbacks.append(
            EvalCallback(
                config.make_env(n_envs=1, seed=eval_seed, eval_env=True),
                eval_freq=max(eval_freq // config.n_envs, 1),
                n_eval_episodes=n_eval_episodes,
                log_path=str(run_dir),
                best_model_save_path=str(run_dir),
                verbose=verbose,
            )
        )
    model.learn(total_timesteps=config.n_timesteps, callback=callbacks or None, progress_bar=progress_bar)
    model_path = run_dir / "model.zip"
    model.save(model_path)
    if isinstance(env, VecNormalize):
        env.save(str(run_dir / "vecnormalize.pkl"))

    eval_env = config.make_env(n_envs=1, seed=eval_seed, eval_env=True)
    if isinstance(eval_env, VecNormalize):
        sync_envs_normalization(env, eval_env)
    mean, std = cast(
        tuple[float, float], evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, deterministic=True)
    )
    eval_env.close()
    env.close()
    info = {
        "env_id": config.env_id,
        "algorithm": f"{config.algo_class.__module__}.{config.algo_class.__qualname__}",
        "hyperparams_file": config.file,
        "entry": config.entry,
        "seed": seed,
        "n_timesteps": config.n_timesteps,
        "final_evaluation": {
            "mean_return": float(mean),
            "std_return": float(std),
            "n_eval_episodes": n_eval_episodes,
            "deterministic": True,
            "eval_seed": eval_seed,
        },
        "versions": {
            "sb3_ddpg_ext": __version__,
            "stable_baselines3": stable_baselines3.__version__,
            "python": platform.python_version(),
        },
        **(extra_info or {}),
    }
    (run_dir / "run.yml").write_text(yaml.safe_dump(info, sort_keys=False))
    return TrainResult(run_dir, model_path, float(mean), float(std), n_eval_episodes, eval_seed)


def _train(args: argparse.Namespace) -> int:
    if args.num_threads > 0:
        th.set_num_threads(args.num_threads)
    overrides = {"n_timesteps": args.n_timesteps} if args.n_timesteps is not None else None
    config = read_hyperparams(args.env, args.hyperparams, overrides=overrides)
    if args.preset is not None:
        config = apply_preset(config, args.preset)
    run_dir = next_run_dir(Path(args.log_folder) / (args.preset or "ddpg_ext"), args.env)
    print(
        f"Training {config.algo_class.__name__} on {args.env} for {config.n_timesteps} steps "
        f"({config.file}, entry {config.entry!r})"
    )
    result = train_and_save(
        config,
        run_dir,
        seed=args.seed,
        eval_freq=args.eval_freq,
        n_eval_episodes=args.n_eval_episodes,
        verbose=args.verbose,
        device=args.device,
        progress_bar=not args.no_progress_bar,
        extra_info={"preset": args.preset, "num_threads": args.num_threads, "command": " ".join(sys.argv)},
    )
    print(f"Saved model to {result.model_path} (hyperparameters: {result.run_dir / 'hyperparams.yml'})")
    print(
        f"Evaluation over {result.n_eval_episodes} episodes: mean return {result.mean_return:.1f} "
        f"+/- {result.std_return:.1f}"
    )
    return 0


def _zoo(args: argparse.Namespace) -> int:
    from sb3_ddpg_ext import zoo

    return zoo.main(args.zoo_args)


def build_parser() -> argparse.ArgumentParser:
    """:return: the parser of the ``sb3-ddpg-ext`` command"""
    parser = argparse.ArgumentParser(prog="sb3-ddpg-ext", description="DDPG for Stable-Baselines3: train, Zoo.")
    sub = parser.add_subparsers(dest="command", required=True)

    train = sub.add_parser(
        "train",
        help="train on an env from its hyperparameter entry, save the model and print its evaluation",
        description="Train from the env's entry of a Zoo-format YAML file (or its 'default' entry), log to "
        "TensorBoard and csv, save the model with its resolved hyperparameters and evaluate it.",
    )
    train.add_argument("--env", default="Pendulum-v1", help="Gymnasium environment id (default: Pendulum-v1)")
    train.add_argument(
        "--hyperparams", default=None, metavar="FILE", help=f"Zoo-format YAML file (default: {DEFAULT_HYPERPARAMS})"
    )
    train.add_argument(
        "--preset",
        choices=list_presets(),
        default=None,
        help="use a preset's algorithm settings instead of the entry's (the env's setup still comes from the entry)",
    )
    train.add_argument("--seed", type=int, default=0, help="seed of the model and the envs (default: 0)")
    train.add_argument("--n-timesteps", type=int, default=None, help="training steps (default: the entry's)")
    train.add_argument(
        "--eval-freq", type=int, default=-1, help="evaluate every N steps during training (default: only at the end)"
    )
    train.add_argument("--n-eval-episodes", "--eval-episodes", type=int, default=10, help="episodes per evaluation")
    train.add_argument("--log-folder", default="logs", help="runs go to LOG_FOLDER/ddpg_ext/ENV_N (default: logs)")
    train.add_argument("--device", default="auto", help="PyTorch device (default: auto)")
    train.add_argument(
        "--num-threads",
        type=int,
        default=1,
        help="PyTorch CPU threads (default: 1, the fastest for small networks, by far on a busy machine; "
        "-1: PyTorch's default)",
    )
    train.add_argument("--verbose", type=int, default=0, help="1: also log to stdout")
    train.add_argument("--no-progress-bar", action="store_true", help="do not show the progress bar")
    train.set_defaults(func=_train)

    zoo = sub.add_parser(
        "zoo",
        add_help=False,
        help="run an RL Zoo script with ddpg_ext registered (python -m sb3_ddpg_ext.zoo)",
        description="sb3-ddpg-ext zoo {train,enjoy,plot_train,plot_from_file,all_plots} [Zoo arguments]",
    )
    zoo.add_argument("zoo_args", nargs=argparse.REMAINDER)
    zoo.set_defaults(func=_zoo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """
    :param argv: the arguments (default: ``sys.argv[1:]``)
    :return: the exit status (2 for a bad hyperparameter file or value, with the error on stderr)
    """
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except HyperparamsError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
