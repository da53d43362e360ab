"""
The stages of one run and its status, which the run protocol (:func:`sb3_ddpg_ext.run.protocol.run_protocol`, the one
sequence of ``train``, ``compare`` and ``tune``) goes through: **begin** (:meth:`RunLifecycle.begin`: the run folder's
``hyperparams.yml``, then ``run.yml`` saying ``running``) or **resume** (:meth:`RunLifecycle.resume`: ``run.yml``
``running`` again, with a :class:`~sb3_ddpg_ext.run.resume.ResumePlan`), **build**
(:func:`sb3_ddpg_ext.run.build.build_run`), **restore** (:meth:`RunLifecycle.restore`: the plan's model and the rest
of its checkpoint), **learn** (then the finite-weights check of any algorithm,
:func:`sb3_ddpg_ext.common.guard.check_model`), **save** (whole or absent, any algorithm: :func:`save_model`),
**complete** (``completed`` with the results) or **fail** (``failed`` with the error, which is raised again), and
**close** the envs whatever happened::

    run_life = RunLifecycle(folder)
    run_life.begin(config, seed)
    with run_life:
        run = run_life.build(config, seed)
        run_life.learn(config.n_timesteps, callbacks)
        run_life.save_model()
        run_life.complete(final_return=...)

A tuning trial has no folder: ``RunLifecycle()`` then builds, learns and closes, and records nothing. A run that
failed to begin (``run.yml`` could not be written) is not marked failed: it never began.
"""

import io
import pickle
from collections.abc import Sequence
from types import TracebackType
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from sb3_ddpg_ext.common import guard
from sb3_ddpg_ext.common.errors import NonFiniteError
from sb3_ddpg_ext.common.files import atomic_write_bytes
from sb3_ddpg_ext.config import EntryConfig
from sb3_ddpg_ext.persistence.checkpoint import attach_checkpoint, latest_checkpoint
from sb3_ddpg_ext.run.build import BuiltRun, build_run
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.resume import ResumePlan

__all__ = ["RunLifecycle", "save_model"]


def save_model(model: Any, folder: RunFolder) -> None:
    """
    Write a run's final ``model.zip`` (any algorithm: ours, SB3's, sb3-contrib's) and, when its env is normalised,
    ``vecnormalize.pkl`` into the folder, each whole or absent: serialised in memory, then written to a temporary file
    in the folder and renamed over the target (:func:`~sb3_ddpg_ext.common.files.atomic_write_bytes`), since SB3's
    ``save`` and ``VecNormalize.save`` write in place. ``vecnormalize.pkl`` first, ``model.zip`` last: a
    ``model.zip`` in the folder always has the statistics its observations were normalised by.

    :param model: the trained model
    :param folder: the run folder
    """
    buffer = io.BytesIO()
    model.save(buffer)  # our DDPG writes its manifest into the zip (sb3_ddpg_ext.persistence.manifest)
    env = model.get_env()
    if isinstance(env, VecNormalize):
        atomic_write_bytes(folder.vecnormalize_file, pickle.dumps(env))  # what VecNormalize.save writes
    atomic_write_bytes(folder.model_file, buffer.getvalue())


class RunLifecycle:
    """
    The lifecycle of one run (see the module's documentation), as a context manager.

    :param folder: the run's folder, to begin (:meth:`begin`) or resume (:meth:`resume`), or begun already
        (:meth:`RunFolder.begin`); None records nothing
    """

    def __init__(self, folder: RunFolder | None = None):
        self.folder = folder
        self.run: BuiltRun | None = None
        self.completed = False
        #: False while :meth:`begin` or :meth:`resume` has not written ``run.yml`` (a failure is then not recorded)
        self.begun = True

    def __enter__(self) -> "RunLifecycle":
        return self

    def begin(self, config: EntryConfig, seed: int, **info: Any) -> None:
        """
        Begin a fresh run in the folder (created if missing): ``hyperparams.yml``, then ``run.yml`` saying
        ``running`` (:meth:`RunFolder.begin`).

        :param config: the checked entry
        :param seed: the run's seed
        :param info: more to record in ``run.yml`` (``eval_freq``, ``method``...)
        """
        if self.folder is None:
            return
        self.begun = False
        self.folder.path.mkdir(parents=True, exist_ok=True)
        self.folder.begin(config, seed, **info)
        self.begun = True

    def resume(self, plan: ResumePlan) -> None:
        """
        Resume the run the plan was made for (:func:`~sb3_ddpg_ext.run.resume.plan_resume`, every check done):
        ``run.yml`` says ``running`` again, with ``resumes`` counted, ``resumed_from`` (the checkpoint, None from step
        0) and why the resumed run is not exact (``resumed_not_exact``), if it is not.

        :param plan: the resume plan of this folder
        :raises ValueError: for another folder's plan
        """
        if self.folder is None or plan.folder.path.resolve() != self.folder.path.resolve():
            raise ValueError(f"the resume plan is {plan.folder.path}'s, not {self.folder}'s")
        self.begun = False
        checkpoint = plan.checkpoint
        changes: dict[str, Any] = {
            "status": "running",
            "resumes": int(plan.info.get("resumes", 0)) + 1,
            "resumed_from": None if checkpoint is None else str(checkpoint.relative_to(self.folder.path)),
        }
        if plan.not_exact:
            changes["resumed_not_exact"] = plan.not_exact
        self.folder.update_info(**changes)
        self.begun = True

    def build(self, config: EntryConfig, seed: int, **kwargs: Any) -> BuiltRun:
        """
        Build the run (its Monitor files and callback paths in the folder, if any).

        :param config: the checked entry
        :param seed: the run's seed
        :param kwargs: further arguments of :func:`~sb3_ddpg_ext.run.build.build_run`
        :return: the run
        """
        run_dir = None if self.folder is None else self.folder.path
        self.run = build_run(config, seed=seed, run_dir=run_dir, **kwargs)
        return self.run

    @property
    def model(self) -> Any:
        """The run's model (after :meth:`build`)."""
        if self.run is None:
            raise RuntimeError("the run is not built yet: call build() first")
        return self.run.model

    def restore(self, plan: ResumePlan | None) -> list[BaseCallback]:
        """
        Put a resumed run's checkpoint in place (after :meth:`build`): the plan's model (read once, as the plan
        decided) takes the run's envs and the rest of the checkpoint (the envs' state, the replay buffer).

        :param plan: the resume plan (None, or a plan without a checkpoint: nothing to restore)
        :return: the callbacks to pass to ``learn`` first (they restore the generators)
        """
        if plan is None or plan.checkpoint is None:
            return []
        run = self.run
        if run is None:
            raise RuntimeError("the run is not built yet: call build() first")
        run.model = plan.model
        return [attach_checkpoint(plan.model, plan.checkpoint, run.env, eval_env=run.eval_env, state=plan.point.state)]

    def learn(self, total_timesteps: int, callbacks: Sequence[BaseCallback] = (), **kwargs: Any) -> None:
        """
        Train the model, then check that its weights and last losses are finite (for every algorithm: DDPG's own
        guard runs during training, SB3's TD3 and SAC have none).

        :param total_timesteps: env steps to train for
        :param callbacks: callbacks of ``learn``
        :param kwargs: further arguments of ``learn`` (``progress_bar``, ``reset_num_timesteps``)
        :raises NonFiniteError: for a weight or loss that is not finite
        """
        self.model.learn(total_timesteps=total_timesteps, callback=list(callbacks) or None, **kwargs)
        guard.check_model(self.model)

    def save_model(self) -> None:
        """
        Save the run's final model into its folder, whole or absent (:func:`save_model`). Call it inside the
        lifecycle: a full disk then marks the run failed, and the temporary file removed no longer takes the space
        that ``run.yml``'s ``failed`` needs.
        """
        if self.folder is None:
            raise RuntimeError("a run without a folder saves nothing")
        save_model(self.model, self.folder)

    def complete(self, **results: Any) -> None:
        """:param results: the run's results, recorded under ``results`` with ``status: completed``"""
        if self.folder is not None:
            self.folder.complete(**results)
        self.completed = True

    def __exit__(
        self, exc_type: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        try:
            if error is not None and self.folder is not None and self.begun:
                if isinstance(error, NonFiniteError):
                    last = latest_checkpoint(self.folder.checkpoint_dir)
                    kept = (
                        f"the last checkpoint, finite, is {last}" if last is not None else "no checkpoint was written"
                    )
                    error.args = (f"{error.args[0]}; {kept}",)
                try:
                    self.folder.fail(error)
                except OSError as write_error:  # a full disk fails run.yml's write too: say so, keep the cause
                    reason = write_error.strerror or write_error
                    error.add_note(f"{self.folder.run_file} could not be marked failed ({reason})")
        finally:
            if self.run is not None:
                self.run.close()
