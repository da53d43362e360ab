"""
Train one run: the run protocol (:mod:`sb3_ddpg_ext.run.protocol`) with ``train``'s evaluation, into its run folder
(:mod:`sb3_ddpg_ext.run.folder`). ``sb3-ddpg-ext train`` is this function behind an argument parser.
"""

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from sb3_ddpg_ext.config import EntryConfig
from sb3_ddpg_ext.run.build import BuiltRun, make_diagnostics_callbacks
from sb3_ddpg_ext.run.evaluation import AtomicEvalCallback, evaluate
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.protocol import Evaluator, run_protocol
from sb3_ddpg_ext.run.resume import ResumePlan, plan_resume

# evaluate and AtomicEvalCallback: their home is run/evaluation.py (0.2.0 had them here; still importable)
__all__ = ["AtomicEvalCallback", "TrainEvaluation", "TrainResult", "evaluate", "train_and_save"]


class TrainEvaluation(Evaluator):
    """
    ``train``'s evaluation: every ``eval_freq`` env steps (<= 0: never) SB3's evaluation into the run folder
    (``evaluations.npz``, ``best_model.zip``: :class:`~sb3_ddpg_ext.run.evaluation.AtomicEvalCallback`), and at the
    end ``n_eval_episodes`` deterministic episodes on a fresh evaluation env seeded ``seeds.eval_env``, recorded as
    ``results.final_evaluation``.

    :param eval_freq: env steps between periodic evaluations (<= 0: only the final one)
    :param n_eval_episodes: episodes of each evaluation, at least 1
    :param verbose: SB3's verbosity
    """

    def __init__(self, eval_freq: int, n_eval_episodes: int, verbose: int = 0):
        if n_eval_episodes < 1:
            raise ValueError(f"n_eval_episodes must be at least 1, got {n_eval_episodes}")
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.verbose = verbose

    def callbacks(self, run: BuiltRun, folder: RunFolder | None) -> list[BaseCallback]:
        if self.eval_freq <= 0:
            return []
        assert run.eval_env is not None
        where = None if folder is None else str(folder.path)
        return [
            AtomicEvalCallback(
                run.eval_env,
                eval_freq=self.eval_freq,
                n_eval_episodes=self.n_eval_episodes,
                log_path=where,
                best_model_save_path=where,
                verbose=self.verbose,
            )
        ]

    def final(self, run: BuiltRun, learn_time: float) -> dict[str, Any]:
        mean, std = evaluate(run, self.n_eval_episodes, fresh=True)
        if not (math.isfinite(mean) and math.isfinite(std)):
            raise FloatingPointError(f"the final evaluation returned {mean} +/- {std}")
        return {
            "final_evaluation": {
                "mean_return": mean,
                "std_return": std,
                "n_eval_episodes": self.n_eval_episodes,
                "deterministic": True,
                "eval_seed": run.seeds.eval_env,
            }
        }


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
    diagnostics: bool = False,
) -> TrainResult:
    """
    Train from a config, save the model and its hyperparameters, evaluate it, in one run folder: the run protocol
    (:func:`~sb3_ddpg_ext.run.protocol.run_protocol`) with ``train``'s evaluation (:class:`TrainEvaluation`), the
    logger's csv and TensorBoard files and checkpoints.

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
    :param diagnostics: also log Q statistics and the critic's overestimation under ``diagnostics/``
        (:func:`~sb3_ddpg_ext.run.build.make_diagnostics_callbacks`: every ``eval_freq`` env steps, else a tenth of
        the budget)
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
        if plan is not None:
            # Everything was checked, and the checkpoint's model read, before anything in the folder changes
            # (run.resume); the run's own settings replace the arguments (RunLifecycle.resume refuses another
            # folder's plan)
            seed, eval_freq = plan.settings.get("seed", seed), plan.settings.get("eval_freq", eval_freq)
            n_eval_episodes = plan.settings.get("n_eval_episodes", n_eval_episodes)
            save_freq = plan.settings.get("save_freq", save_freq)
            checkpoint_replay_buffer = plan.settings.get("checkpoint_replay_buffer", checkpoint_replay_buffer)
        observers = list(callbacks)
        if diagnostics:
            observers += make_diagnostics_callbacks(config, seed, eval_freq, n_eval_episodes, verbose=verbose)
        outcome = run_protocol(
            config,
            TrainEvaluation(eval_freq, n_eval_episodes, verbose=verbose),
            seed,
            folder,
            plan=plan,
            info={
                "eval_freq": eval_freq,
                "n_eval_episodes": n_eval_episodes,
                "save_freq": save_freq,
                "checkpoint_replay_buffer": checkpoint_replay_buffer,
                **dict(extra_info or {}),
            },
            save=True,
            save_freq=save_freq,
            checkpoint_replay_buffer=checkpoint_replay_buffer,
            log_formats=["stdout", "csv", "tensorboard"] if verbose else ["csv", "tensorboard"],
            callbacks=observers,
            progress_bar=progress_bar,
            allow_paths_outside_run=allow_paths_outside_run,
            verbose=verbose,
            device=device,
        )
    final = outcome.results["final_evaluation"]
    return TrainResult(
        folder.path, folder.model_file, final["mean_return"], final["std_return"], n_eval_episodes, final["eval_seed"]
    )
