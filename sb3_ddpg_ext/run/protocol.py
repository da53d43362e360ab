"""
One run, one protocol: :func:`run_protocol` is the whole sequence of a run of ``train``, ``compare`` and ``tune``,
through the stages of :class:`~sb3_ddpg_ext.run.lifecycle.RunLifecycle`:

#. **begin** a fresh run (``hyperparams.yml``, ``run.yml`` saying ``running``) or **resume** one from its
   :class:`~sb3_ddpg_ext.run.resume.ResumePlan` (``run.yml`` ``running`` again; the logs written up to the checkpoint
   read, to be cut back whole: :mod:`sb3_ddpg_ext.persistence.resume_logs`);
#. **build** the envs, the model and the entry's callbacks (:func:`sb3_ddpg_ext.run.build.build_run`; the Monitors in
   the run folder, appending on a resume);
#. **restore** a resumed run's checkpoint (the plan's model, the envs' state, the replay buffer, the generators, the
   logger's rows and the evaluation history);
#. **learn** the steps left, with the entry's callbacks, the caller's, a checkpoint every ``save_freq`` env steps and
   the evaluator's periodic evaluation (in that order), then check that the weights are finite;
#. **save** the final ``model.zip`` and ``vecnormalize.pkl``, each whole or absent, for any algorithm
   (:func:`~sb3_ddpg_ext.run.lifecycle.save_model`);
#. the **final evaluation** (the evaluator's :meth:`Evaluator.final`), which gives the results;
#. **complete** (``run.yml``: ``completed`` with the results) or **fail** (``failed`` with the error, raised again);
#. **close** the envs, whatever happened.

The commands differ only in the :class:`Evaluator` they plug in and in what they ask to be recorded:

===========  ============================================================  ==========================================
command      evaluator                                                     recorded
===========  ============================================================  ==========================================
``train``    :class:`~sb3_ddpg_ext.run.training.TrainEvaluation`           a run folder: checkpoints, logs,
                                                                           ``evaluations.npz``, the model;
                                                                           ``results.final_evaluation``
``compare``  :class:`~sb3_ddpg_ext.compare.cell.CellEvaluation`            a run folder: ``evaluations.json``, with
                                                                           ``--save-models`` the model; the results
``tune``     :class:`~sb3_ddpg_ext.tuning.objective.TrialEvaluator`        nothing (no folder): the trial's reports
===========  ============================================================  ==========================================

Every periodic evaluation follows one schedule (when ``num_timesteps`` crosses a multiple of ``eval_freq``, in env
steps whatever ``n_envs``) and syncs the evaluation env's normalisation first
(:mod:`sb3_ddpg_ext.diagnostics.schedule`).
"""

import functools
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.logger import configure

from sb3_ddpg_ext.config import EntryConfig
from sb3_ddpg_ext.persistence.checkpoint import RunCheckpointCallback
from sb3_ddpg_ext.persistence.resume_logs import KeptLogs
from sb3_ddpg_ext.run.build import BuiltRun
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.lifecycle import RunLifecycle
from sb3_ddpg_ext.run.resume import ResumePlan

__all__ = ["Evaluator", "RunOutcome", "run_protocol"]


class Evaluator:
    """
    What a command plugs into the protocol: its periodic evaluation (callbacks of ``learn``, on the package's
    schedule) and its final evaluation, which gives the results ``run.yml`` records. The base evaluates nothing.
    """

    def callbacks(self, run: BuiltRun, folder: RunFolder | None) -> list[BaseCallback]:
        """
        :param run: the built run (its evaluation env, if built)
        :param folder: its folder (None: a run that records nothing)
        :return: the periodic evaluation's callbacks (an ``EvalCallback`` among them gets a resumed run's
            evaluation history back)
        """
        return []

    def started(self) -> None:
        """Called just before learning starts (a clock to start)."""

    def final(self, run: BuiltRun, learn_time: float) -> dict[str, Any]:
        """
        The final evaluation, after learning and the save.

        :param run: the run, trained
        :param learn_time: seconds ``learn`` took (periodic evaluations included)
        :return: the results (``run.yml``'s ``results``)
        """
        return {}


@dataclass
class RunOutcome:
    """
    What :func:`run_protocol` ran.

    :param run: the run (its envs closed; its model trained)
    :param results: the evaluator's results, as recorded
    :param learn_time: seconds ``learn`` took
    :param folder: the run's folder (None: none)
    """

    run: BuiltRun
    results: dict[str, Any] = field(default_factory=dict)
    learn_time: float = 0.0
    folder: RunFolder | None = None


def run_protocol(
    config: EntryConfig,
    evaluator: Evaluator,
    seed: int = 0,
    folder: RunFolder | None = None,
    plan: ResumePlan | None = None,
    info: Mapping[str, Any] | None = None,
    n_timesteps: int | None = None,
    save: bool = False,
    save_freq: int = 0,
    checkpoint_replay_buffer: bool = True,
    log_formats: Sequence[str] | None = None,
    callbacks: Sequence[BaseCallback] = (),
    progress_bar: bool = False,
    **build_kwargs: Any,
) -> RunOutcome:
    """
    Run one run through the protocol (see the module's documentation).

    :param config: the checked entry (a resumed run's: ``plan.config``)
    :param evaluator: the command's evaluation
    :param seed: the run's seed
    :param folder: the run's folder (None: nothing is recorded, saved or checkpointed; a plan gives its own)
    :param plan: resume this plan's run instead of beginning one
    :param info: more to record in a fresh run's ``run.yml``
    :param n_timesteps: the budget in env steps (default: the entry's); a resumed run learns what is left of it
    :param save: save the final model into the folder
    :param save_freq: env steps between checkpoints (<= 0: none)
    :param checkpoint_replay_buffer: checkpoints hold the replay buffer
    :param log_formats: SB3's logger writes these formats into the folder (``csv``, ``tensorboard``, ``stdout``;
        a resumed run's rows up to its checkpoint kept); None: the model's own logger
    :param callbacks: more callbacks of ``learn``, after the entry's and before the checkpoints
    :param progress_bar: show a progress bar
    :param build_kwargs: further arguments of :func:`~sb3_ddpg_ext.run.build.build_run` (``verbose``, ``device``,
        ``allow_paths_outside_run``, ``with_eval_env``)
    :return: what ran
    """
    if plan is not None:
        folder = plan.folder if folder is None else folder
    if folder is None and (save or save_freq > 0 or log_formats is not None):
        raise ValueError("a run without a folder saves, checkpoints and logs nothing")
    budget = config.n_timesteps if n_timesteps is None else n_timesteps
    run_life = RunLifecycle(folder)
    # Begin or resume, before the lifecycle: a run.yml that could not be written marks nothing failed
    if plan is not None:
        run_life.resume(plan)
    else:
        run_life.begin(config, seed, **dict(info or {}))
    with run_life:
        # What the run wrote up to the checkpoint, read first: the resumed Monitors append and the logger's CSV writes
        # a temporary file, until kept.restore cuts each file back whole (persistence.resume_logs)
        resumed = plan is not None and plan.checkpoint is not None
        kept = KeptLogs.read(plan.folder.path, plan.step) if plan is not None and resumed else None
        run = run_life.build(config, seed, monitor_append=kept is not None, **build_kwargs)
        restore = run_life.restore(plan)
        model = run.model
        if log_formats is not None and folder is not None:
            formats = list(log_formats)
            model.set_logger(configure(str(folder.path), formats) if kept is None else kept.logger(formats))
        all_callbacks = [*restore, *run.callbacks, *callbacks]
        if save_freq > 0 and folder is not None:
            all_callbacks.append(
                RunCheckpointCallback(
                    save_freq,
                    folder.checkpoint_dir,
                    include_replay_buffer=checkpoint_replay_buffer,
                    eval_env=run.eval_env,
                    on_save=functools.partial(_record_checkpoint, folder),
                )
            )
        periodic = evaluator.callbacks(run, folder)
        all_callbacks += periodic
        if kept is not None:
            kept.restore(model, next((c for c in periodic if isinstance(c, EvalCallback)), None))
        evaluator.started()
        start = time.perf_counter()
        run_life.learn(
            max(0, budget - (model.num_timesteps if resumed else 0)),
            all_callbacks,
            progress_bar=progress_bar,
            reset_num_timesteps=not resumed,
        )
        learn_time = time.perf_counter() - start
        if save:  # inside the lifecycle, whole or absent: a full disk leaves no half file and marks the run failed
            run_life.save_model()
        results = evaluator.final(run, learn_time)
        run_life.complete(**results)
    return RunOutcome(run, results, learn_time, folder)


def _record_checkpoint(folder: RunFolder, path: Path) -> None:
    """``run.yml`` names the checkpoint just written (``last_checkpoint``)."""
    folder.update_info(last_checkpoint=str(path.relative_to(folder.path)))
