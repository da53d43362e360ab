"""
``sb3-ddpg-ext train --env Pendulum-v1``: train from the env's entry of ``hyperparams/ddpg_ext.yml`` (read by the
safe reader, :mod:`sb3_ddpg_ext.config`), with a progress bar, logs to TensorBoard and csv, save the model with its
resolved hyperparameters into a run folder (:mod:`sb3_ddpg_ext.run.folder`) and print the final evaluation. The
command parses and prints: the run is :func:`sb3_ddpg_ext.run.training.train_and_save` (the run protocol), its
``--diagnostics`` callbacks included.
"""

import argparse
import shutil
import sys
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.cli.args import device, non_negative_int, num_threads, positive_int
from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS, HyperparamsError
from sb3_ddpg_ext.presets import list_presets
from sb3_ddpg_ext.run.build import probe_env, resolve_config
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.resume import RUN_OPTIONS, ResumePlan, plan_resume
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


def _plan_resume(args: argparse.Namespace) -> ResumePlan:
    """The plan of ``--resume`` (:func:`sb3_ddpg_ext.run.resume.plan_resume`), given the options beside it."""
    options = [option for option, _, _ in RUN_OPTIONS] + ["--hyperparams", "--checkpoint-without-buffer"]
    given = {option: getattr(args, option[2:].replace("-", "_")) for option in options}
    return plan_resume(args.resume, given=given, unsafe_pickle=args.unsafe_pickle, device=args.device)


def _train(args: argparse.Namespace) -> int:
    if args.resume is None or not Path(args.resume).is_dir():
        return _train_held(args)
    # The run folder is this command's from before the plan reads it to the end (a second resume of it is refused,
    # one line, and so is a folder that cannot be written); train_and_save holds the same lock (nested)
    with RunFolder(args.resume).lock():
        return _train_held(args)


def _train_held(args: argparse.Namespace) -> int:
    threads_line = set_num_threads(args.num_threads)
    # Defaults filled here: None in the parser tells a resume which options were given (see run.resume); a resume's
    # plan replaces them with the run's own (train_and_save)
    settings: dict[str, Any] = {
        "seed": 0 if args.seed is None else args.seed,
        "eval_freq": -1 if args.eval_freq is None else args.eval_freq,
        "n_eval_episodes": 10 if args.n_eval_episodes is None else args.n_eval_episodes,
        "save_freq": 0 if args.save_freq is None else args.save_freq,
        "checkpoint_replay_buffer": not args.checkpoint_without_buffer,
    }
    plan = None
    if args.resume is not None:
        plan = _plan_resume(args)
        config, folder = plan.config, plan.folder
        print("\n".join(plan.describe()))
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
            diagnostics=args.diagnostics,
            resume=plan or False,
            allow_paths_outside_run=args.allow_paths_outside_run,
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
