"""
``sb3-ddpg-ext train --env Pendulum-v1``: train from the env's entry of ``hyperparams/ddpg_ext.yml`` (read by the
safe reader, :mod:`sb3_ddpg_ext.config`), with a progress bar, logs to TensorBoard and csv, save the model with its
resolved hyperparameters into a run folder (:mod:`sb3_ddpg_ext.run.folder`) and print the final evaluation.
"""

import argparse
import shutil
import sys
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.cli.args import device, non_negative_int, num_threads, positive_int
from sb3_ddpg_ext.common.validation import check_bool, check_int, check_seed
from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS, HyperparamsError
from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.persistence.manifest import has_manifest
from sb3_ddpg_ext.presets import PRESETS, list_presets
from sb3_ddpg_ext.run.build import probe_env, resolve_config
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.resume import ResumePoint, check_hyperparams_unchanged, find_resume_point
from sb3_ddpg_ext.run.training import train_and_save


def set_num_threads(n: int | None) -> str:
    """
    Set this process's PyTorch CPU threads.

    :param n: threads (None: the default, one; -1: PyTorch's default, unchanged)
    :return: one line saying what was chosen and why
    """
    import torch as th

    from sb3_ddpg_ext.distributed.workers import choose_threads

    threads, reason = choose_threads(n)
    if threads > 0:
        th.set_num_threads(threads)
    return f"PyTorch: {th.get_num_threads()} thread(s) ({reason})"


def _resume_settings(args: argparse.Namespace) -> tuple[Any, RunFolder, dict[str, Any], ResumePoint]:
    """The config, folder and settings of the run ``--resume`` names, read back from its ``run.yml``."""
    folder = RunFolder(args.resume)
    if not folder.path.is_dir():
        raise HyperparamsError("no such run folder", file=args.resume)
    try:
        info = folder.read_info()
    except (FileNotFoundError, ValueError) as error:
        raise HyperparamsError(str(error), file=args.resume) from None
    if info.get("status") == "completed":
        raise HyperparamsError("this run is already completed: nothing to resume", file=args.resume)
    preset = info.get("preset")
    algo = PRESETS[preset].algo if isinstance(preset, str) and preset in PRESETS else "ddpg_ext"
    if not isinstance(info.get("env_id"), str):
        raise HyperparamsError(f"env_id must be an env id, got {info.get('env_id')!r}", file=folder.run_file)
    # The run's own resolved entry, read by the same safe reader as any file
    config = resolve_config(info["env_id"], folder.hyperparams_file, algo=algo)
    # ...and its settings by the command line's own rules
    checks = {
        "seed": lambda value: check_seed("seed", value, allow_none=False),
        "eval_freq": lambda value: check_int("eval_freq", value),
        "n_eval_episodes": lambda value: check_int("n_eval_episodes", value, minimum=1),
        "save_freq": lambda value: check_int("save_freq", value, minimum=0),
        "checkpoint_replay_buffer": lambda value: check_bool("checkpoint_replay_buffer", value),
    }
    settings: dict[str, Any] = {}
    for key, check in checks.items():
        if key in info:
            try:
                settings[key] = check(info[key])
            except (TypeError, ValueError) as error:
                raise HyperparamsError(str(error), file=folder.run_file, key=key) from None
    _refuse_changed_options(args, info, folder)
    check_hyperparams_unchanged(folder, info)
    point = find_resume_point(
        folder, info, weights_only=issubclass(config.algo_class, DDPG), unsafe_pickle=args.unsafe_pickle
    )
    if (
        point.checkpoint is not None
        and issubclass(config.algo_class, DDPG)
        and has_manifest(point.checkpoint / "model.zip")
    ):
        try:
            # Weights-only, with its bounds: a model file that cannot be rebuilt (or asks for more than it holds)
            # is refused here, before the folder changes (SB3's algorithms' files can only be unpickled)
            DDPG.load(point.checkpoint / "model.zip", device="cpu")
        except (OSError, ValueError) as error:
            raise HyperparamsError(f"the latest checkpoint cannot be read: {error}", file=point.checkpoint) from None
    return config, folder, settings, point


#: The options that define a run: (option, ``run.yml``'s key, the value recorded for a run started without it).
_RUN_OPTIONS = (
    ("--env", "env_id", None),
    ("--seed", "seed", 0),
    ("--n-timesteps", "n_timesteps", None),
    ("--preset", "preset", None),
    ("--eval-freq", "eval_freq", -1),
    ("--n-eval-episodes", "n_eval_episodes", 10),
    ("--save-freq", "save_freq", 0),
)


def _refuse_changed_options(args: argparse.Namespace, info: dict[str, Any], folder: RunFolder) -> None:
    """``--resume`` continues a run as it started: an option that defines the run and differs from ``run.yml`` (or
    ``--hyperparams``, the run's entry being its own ``hyperparams.yml``) is refused, never silently ignored."""
    if args.hyperparams is not None:
        raise HyperparamsError(
            f"--hyperparams cannot be given with --resume: the run's entry is {folder.hyperparams_file}",
            file="command line",
        )
    for option, key, default in _RUN_OPTIONS:
        given = getattr(args, option[2:].replace("-", "_"))
        if given is not None and given != info.get(key, default):
            raise HyperparamsError(
                f"{option} {given} differs from the run's {key} {info.get(key, default)!r} ({folder.run_file}): "
                f"--resume continues the run as it started; leave {option} out",
                file="command line",
            )
    if args.checkpoint_without_buffer and info.get("checkpoint_replay_buffer", True):
        raise HyperparamsError(
            f"--checkpoint-without-buffer differs from the run's checkpoint_replay_buffer true ({folder.run_file}): "
            "leave it out with --resume",
            file="command line",
        )


def _diagnostics(config: Any, settings: dict[str, Any], args: argparse.Namespace) -> list[Any]:
    """The callbacks of ``--diagnostics``: Q statistics and the overestimation along evaluation episodes."""
    from sb3_ddpg_ext.common.seeding import Seeds
    from sb3_ddpg_ext.diagnostics import OverestimationCallback, QStatsCallback
    from sb3_ddpg_ext.run.build import make_env

    eval_freq = settings["eval_freq"] if settings["eval_freq"] > 0 else max(config.n_timesteps // 10, 1)
    return [
        QStatsCallback(log_freq=max(eval_freq // 10, 1)),
        OverestimationCallback(
            lambda: make_env(config, n_envs=1, seed=Seeds(settings["seed"]).eval_env, eval_env=True),
            eval_freq=eval_freq,
            n_eval_episodes=settings["n_eval_episodes"],
            verbose=args.verbose,
        ),
    ]


def _train(args: argparse.Namespace) -> int:
    threads_line = set_num_threads(args.num_threads)
    # Defaults filled here: None in the parser tells a resume which options were given (see _refuse_changed_options)
    settings: dict[str, Any] = {
        "seed": 0 if args.seed is None else args.seed,
        "eval_freq": -1 if args.eval_freq is None else args.eval_freq,
        "n_eval_episodes": 10 if args.n_eval_episodes is None else args.n_eval_episodes,
        "save_freq": 0 if args.save_freq is None else args.save_freq,
        "checkpoint_replay_buffer": not args.checkpoint_without_buffer,
    }
    if args.resume is not None:
        config, folder, saved, point = _resume_settings(args)
        settings.update(saved)
        where = (
            f"from {point.checkpoint.relative_to(folder.path)} (step {point.step})"
            if point.checkpoint is not None
            else "from step 0 (the run wrote no checkpoint)"
        )
        print(
            f"Resuming {folder.path} {where}: {config.algo_class.__name__} on {config.env_id}, "
            f"{config.n_timesteps} steps"
        )
        if point.not_exact:
            print(f"note: the resumed run is not exact ({'; '.join(point.not_exact)}); run.yml records it")
    else:
        if args.unsafe_pickle:
            raise HyperparamsError("--unsafe-pickle is for --resume only", file="command line")
        env_id = args.env or "Pendulum-v1"
        overrides = {"n_timesteps": args.n_timesteps} if args.n_timesteps is not None else None
        # Everything that can be refused is checked before the run folder exists: a refused start leaves nothing
        config = resolve_config(env_id, args.hyperparams, preset=args.preset, overrides=overrides)
        probe_env(config)  # env_kwargs the env takes but cannot run with
        folder = RunFolder.create(Path(args.log_folder) / (args.preset or "ddpg_ext"), env_id)
        print(
            f"Training {config.algo_class.__name__} on {env_id} for {config.n_timesteps} steps "
            f"({config.file}, entry {config.entry!r}) in {folder.path}"
        )
    print(threads_line)
    try:
        result = train_and_save(
            config,
            folder,
            verbose=args.verbose,
            device=args.device,
            progress_bar=not args.no_progress_bar,
            extra_info={"preset": args.preset, "num_threads": 1 if args.num_threads is None else args.num_threads},
            callbacks=_diagnostics(config, settings, args) if args.diagnostics else (),
            resume=args.resume is not None,
            allow_paths_outside_run=args.allow_paths_outside_run,
            unsafe_pickle=args.unsafe_pickle,
            **settings,
        )
    except HyperparamsError:
        if args.resume is None:
            # A bad input found while building (an env refusing its env_kwargs...): no half-made run folder is left
            shutil.rmtree(folder.path, ignore_errors=True)
        raise
    except Exception as error:  # the run itself failed: run.yml says so, with the error
        if args.resume is None and not folder.run_file.is_file():
            # run.yml could not even be written (a full disk): the run never began, leave no half-made folder
            shutil.rmtree(folder.path, ignore_errors=True)
            print(f"error: cannot begin the run in {folder.path} ({type(error).__name__}: {error})", file=sys.stderr)
            return 1
        notes = "".join(f"; {note}" for note in getattr(error, "__notes__", []))  # run.yml could not say so
        message = " ".join(f"{type(error).__name__}: {error}".split())
        print(f"error: the run failed ({message}){notes}; see {folder.run_file}", file=sys.stderr)
        return 1
    print(f"Saved model to {result.model_path} (hyperparameters: {result.run_dir / 'hyperparams.yml'})")
    print(
        f"Evaluation over {result.n_eval_episodes} episodes: mean return {result.mean_return:.1f} "
        f"+/- {result.std_return:.1f}"
    )
    return 0


def add_parser(sub: Any) -> None:
    """:param sub: the ``sb3-ddpg-ext`` subparsers"""
    train = sub.add_parser(
        "train",
        help="train on an env from its hyperparameter entry, save the model and print its evaluation",
        description="Train from the env's entry of a Zoo-format YAML file (or its 'default' entry), log to "
        "TensorBoard and csv, save the model with its resolved hyperparameters and evaluate it.",
    )
    train.add_argument("--env", default=None, help="Gymnasium environment id (default: Pendulum-v1)")
    train.add_argument(
        "--hyperparams", default=None, metavar="FILE", help=f"Zoo-format YAML file (default: {DEFAULT_HYPERPARAMS})"
    )
    train.add_argument(
        "--preset",
        choices=list_presets(),
        default=None,
        help="use a preset's algorithm settings instead of the entry's (the env's setup still comes from the entry)",
    )
    train.add_argument(
        "--seed", type=non_negative_int, default=None, help="seed of the model, the envs and the noise (default: 0)"
    )
    train.add_argument("--n-timesteps", type=positive_int, default=None, help="training steps (default: the entry's)")
    train.add_argument(
        "--eval-freq", type=int, default=None, help="evaluate every N steps during training (default: only at the end)"
    )
    train.add_argument(
        "--n-eval-episodes", "--eval-episodes", type=positive_int, default=None, help="episodes per evaluation (10)"
    )
    train.add_argument("--log-folder", default="logs", help="runs go to LOG_FOLDER/ddpg_ext/ENV_N (default: logs)")
    train.add_argument("--device", type=device, default="auto", help="PyTorch device (default: auto)")
    train.add_argument(
        "--num-threads",
        type=num_threads,
        default=None,
        help="PyTorch CPU threads, at most the cores (default: 1: small networks gain little from more threads, and "
        "threads beyond the free cores slow the run, see docs/performance; -1: PyTorch's default)",
    )
    train.add_argument(
        "--diagnostics",
        action="store_true",
        help="log Q statistics of replay batches (histograms in TensorBoard) and the critic's overestimation along "
        "evaluation episodes (every --eval-freq steps, else a tenth of the budget) under diagnostics/",
    )
    train.add_argument("--verbose", type=int, choices=(0, 1, 2), default=0, help="1: also log to stdout")
    train.add_argument("--no-progress-bar", action="store_true", help="do not show the progress bar")
    train.add_argument(
        "--save-freq",
        type=non_negative_int,
        default=None,
        help="write a checkpoint every N steps into RUN/checkpoints (model, optimisers, replay buffer, generators, "
        "envs): a killed run resumes exactly with --resume (default: 0, none)",
    )
    train.add_argument(
        "--checkpoint-without-buffer",
        action="store_true",
        help="leave the replay buffer out of checkpoints: smaller and faster, but a resumed run is no longer exact",
    )
    train.add_argument(
        "--allow-paths-outside-run",
        action="store_true",
        help="let the entry's callbacks write where the YAML file says (default: only inside the run folder)",
    )
    train.add_argument(
        "--resume",
        metavar="RUN_DIR",
        default=None,
        help="continue a killed run from its latest checkpoint (its settings come from RUN_DIR/run.yml: options "
        "that differ from them are refused)",
    )
    train.add_argument(
        "--unsafe-pickle",
        action="store_true",
        help="with --resume: let a checkpoint's model.zip without a manifest be unpickled (SB3's TD3/SAC, "
        "0.1.0 files); only for run folders you trust",
    )
    train.set_defaults(func=_train)
