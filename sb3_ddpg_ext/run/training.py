"""
Train one run: build it (:mod:`sb3_ddpg_ext.run.build`), learn, save and evaluate it into its run folder
(:mod:`sb3_ddpg_ext.run.folder`). ``sb3-ddpg-ext train`` is this function behind an argument parser.
"""

import io
import math
import os
import pickle
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from sb3_ddpg_ext.common.files import atomic_write_bytes
from sb3_ddpg_ext.config import EntryConfig
from sb3_ddpg_ext.persistence.checkpoint import RunCheckpointCallback, attach_checkpoint
from sb3_ddpg_ext.persistence.resume_logs import KeptLogs
from sb3_ddpg_ext.run.evaluation import AtomicEvalCallback, evaluate
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.lifecycle import RunLifecycle
from sb3_ddpg_ext.run.resume import ResumePlan, plan_resume

# evaluate and AtomicEvalCallback: their home is run/evaluation.py (0.2.0 had them here; still importable)
__all__ = ["AtomicEvalCallback", "TrainResult", "evaluate", "train_and_save"]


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


def train_and_save(
    config: EntryConfig,
    run_dir: "str | os.PathLike[str] | RunFolder",
    seed: int = 0,
    eval_freq: int = -1,
    n_eval_episodes: int = 10,
    verbose: int = 0,
    device: str = "auto",
    progress_bar: bool = True,
    extra_info: Mapping[str, Any] | None = None,
    callbacks: Sequence[BaseCallback] = (),
    save_freq: int = 0,
    checkpoint_replay_buffer: bool = True,
    resume: "bool | ResumePlan" = False,
    allow_paths_outside_run: bool = False,
    unsafe_pickle: bool = False,
) -> TrainResult:
    """
    Train from a config, save the model and its hyperparameters, evaluate it, in one run folder.

    ``run.yml`` says ``status: running`` from the start, and ``completed`` with the final evaluation under
    ``results`` at the end; an error on the way marks it ``failed`` with the error, and is raised again. With
    ``save_freq`` a checkpoint (:mod:`sb3_ddpg_ext.persistence.checkpoint`) is written every ``save_freq`` steps;
    ``resume`` continues the run of ``run_dir`` from its latest checkpoint, to the same weights as an uninterrupted run.

    :param config: the checked entry (:func:`sb3_ddpg_ext.run.build.resolve_config`)
    :param run_dir: the run's folder (created if it does not exist), or a :class:`RunFolder`
    :param seed: the run's seed (see :class:`sb3_ddpg_ext.common.seeding.Seeds`)
    :param eval_freq: evaluate every this many steps during training (<= 0: only at the end)
    :param n_eval_episodes: episodes of each evaluation, at least 1
    :param verbose: SB3's verbosity (1 also logs to stdout)
    :param device: PyTorch device
    :param progress_bar: show a progress bar
    :param extra_info: more to record in ``run.yml``
    :param callbacks: more callbacks for ``learn``
    :param save_freq: env steps between checkpoints (<= 0: none)
    :param checkpoint_replay_buffer: checkpoints hold the replay buffer (False: smaller, resumed runs not exact)
    :param resume: continue the run in ``run_dir`` from its latest checkpoint (from the start if it never wrote one):
        its :class:`~sb3_ddpg_ext.run.resume.ResumePlan` (True: planned here by
        :func:`~sb3_ddpg_ext.run.resume.plan_resume`; a refusal changes nothing), whose checkpoint's model is the
        run's and whose settings replace ``seed``, ``eval_freq``, ``n_eval_episodes``, ``save_freq`` and
        ``checkpoint_replay_buffer``; what makes the resumed run inexact is recorded in ``run.yml`` under
        ``resumed_not_exact``
    :param allow_paths_outside_run: let the entry's callbacks write outside the run folder
    :param unsafe_pickle: with ``resume=True``, allow a checkpoint whose ``model.zip`` would be unpickled (no
        manifest)
    :return: what was written and measured
    :raises RunFolderError: when another process holds the run folder, or it cannot be written (nothing changed)
    """
    if n_eval_episodes < 1:
        raise ValueError(f"n_eval_episodes must be at least 1, got {n_eval_episodes}")
    folder = run_dir if isinstance(run_dir, RunFolder) else RunFolder(run_dir)
    if not (isinstance(resume, ResumePlan) or resume):
        folder.path.mkdir(parents=True, exist_ok=True)
    # The folder is this process's until the run ends: a second run or resume of it is refused (RunFolder.lock), and
    # one that cannot be written is refused before anything changes
    with folder.lock():
        plan: ResumePlan | None = None
        if isinstance(resume, ResumePlan):
            plan = resume
        elif resume:
            plan = plan_resume(folder, unsafe_pickle=unsafe_pickle, device=device)
        checkpoint = None
        if plan is not None:
            # Everything was checked, and the checkpoint's model read, before anything in the folder changes
            # (run.resume)
            if plan.folder.path.resolve() != folder.path.resolve():
                raise ValueError(f"the resume plan is {plan.folder.path}'s, not {folder.path}'s")
            seed, eval_freq = plan.settings.get("seed", seed), plan.settings.get("eval_freq", eval_freq)
            n_eval_episodes = plan.settings.get("n_eval_episodes", n_eval_episodes)
            save_freq = plan.settings.get("save_freq", save_freq)
            checkpoint_replay_buffer = plan.settings.get("checkpoint_replay_buffer", checkpoint_replay_buffer)
            checkpoint = plan.checkpoint
            changes: dict[str, Any] = {
                "status": "running",
                "resumes": int(plan.info.get("resumes", 0)) + 1,
                "resumed_from": None if checkpoint is None else str(checkpoint.relative_to(folder.path)),
            }
            if plan.not_exact:
                changes["resumed_not_exact"] = plan.not_exact
            folder.update_info(**changes)
        else:
            folder.begin(
                config,
                seed,
                eval_freq=eval_freq,
                n_eval_episodes=n_eval_episodes,
                save_freq=save_freq,
                checkpoint_replay_buffer=checkpoint_replay_buffer,
                **dict(extra_info or {}),
            )
        with RunLifecycle(folder) as run_life:
            # What the run wrote up to the checkpoint, read first: the resumed Monitors append and the logger's CSV
            # writes a temporary file, until kept.restore cuts each file back whole (persistence.resume_logs)
            kept = KeptLogs.read(folder.path, plan.step) if plan is not None and checkpoint is not None else None
            # A resumed run's Monitors append (nothing is cut back until kept.restore replaces each file whole)
            run = run_life.build(
                config,
                seed,
                allow_paths_outside_run=allow_paths_outside_run,
                monitor_append=kept is not None,
                verbose=verbose,
                device=device,
            )
            restore: list[BaseCallback] = []
            if plan is not None and checkpoint is not None:
                # The plan's model (read once, as the plan decided), given the run's envs and the rest of the checkpoint
                run.model = plan.model
                restore.append(
                    attach_checkpoint(plan.model, checkpoint, run.env, eval_env=run.eval_env, state=plan.point.state)
                )
            model = run.model
            formats = ["stdout", "csv", "tensorboard"] if verbose else ["csv", "tensorboard"]
            model.set_logger(configure(str(folder.path), formats) if kept is None else kept.logger(formats))
            all_callbacks = [*restore, *run.callbacks, *callbacks]
            if save_freq > 0:
                all_callbacks.append(
                    RunCheckpointCallback(
                        save_freq,
                        folder.checkpoint_dir,
                        include_replay_buffer=checkpoint_replay_buffer,
                        eval_env=run.eval_env,
                        on_save=lambda path: _record_checkpoint(folder, path),
                    )
                )
            eval_callback = None
            if eval_freq > 0:
                assert run.eval_env is not None
                eval_callback = AtomicEvalCallback(
                    run.eval_env,
                    eval_freq=max(eval_freq // config.n_envs, 1),
                    n_eval_episodes=n_eval_episodes,
                    log_path=str(folder.path),
                    best_model_save_path=str(folder.path),
                    verbose=verbose,
                )
                all_callbacks.append(eval_callback)
            if kept is not None:
                kept.restore(model, eval_callback)
            run_life.learn(
                max(0, config.n_timesteps - (model.num_timesteps if checkpoint is not None else 0)),
                all_callbacks,
                progress_bar=progress_bar,
                reset_num_timesteps=checkpoint is None,
            )
            # Inside the lifecycle, and whole or not at all: a full disk leaves no truncated model.zip and marks the
            # run failed (SB3's algorithms' save writes in place: through a buffer here)
            buffer = io.BytesIO()
            model.save(buffer)
            atomic_write_bytes(folder.model_file, buffer.getvalue())
            env = model.get_env()
            if isinstance(env, VecNormalize):
                atomic_write_bytes(folder.vecnormalize_file, pickle.dumps(env))  # what VecNormalize.save writes
            mean, std = evaluate(run, n_eval_episodes, fresh=True)
            if not (math.isfinite(mean) and math.isfinite(std)):
                raise FloatingPointError(f"the final evaluation returned {mean} +/- {std}")
            run_life.complete(
                final_evaluation={
                    "mean_return": mean,
                    "std_return": std,
                    "n_eval_episodes": n_eval_episodes,
                    "deterministic": True,
                    "eval_seed": run.seeds.eval_env,
                }
            )
    return TrainResult(folder.path, folder.model_file, mean, std, n_eval_episodes, run.seeds.eval_env)


def _record_checkpoint(folder: RunFolder, path: Path) -> None:
    folder.update_info(last_checkpoint=str(path.relative_to(folder.path)))
