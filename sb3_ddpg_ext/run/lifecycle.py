"""
One run's lifecycle, the same for ``train``, ``compare`` and ``tune``: **begin** (the run folder's ``run.yml`` says
``running``), **build** (:func:`sb3_ddpg_ext.run.build.build_run`), **learn** (then the finite-weights check of any
algorithm, :func:`sb3_ddpg_ext.common.guard.check_model`), **save** (whole or absent: :meth:`RunLifecycle.save_model`),
**complete** (``completed`` with the results) or **fail** (``failed`` with the error, which is raised again), and
**close** the envs whatever happened::

    folder.begin(config, seed)
    with RunLifecycle(folder) as run_life:
        run = run_life.build(config, seed)
        run_life.learn(config.n_timesteps, callbacks)
        run_life.complete(final_return=...)

A tuning trial has no folder: ``RunLifecycle()`` then builds, learns and closes, and records nothing.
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
from sb3_ddpg_ext.persistence.checkpoint import latest_checkpoint
from sb3_ddpg_ext.run.build import BuiltRun, build_run
from sb3_ddpg_ext.run.folder import RunFolder

__all__ = ["RunLifecycle"]


class RunLifecycle:
    """
    The lifecycle of one run (see the module's documentation), as a context manager.

    :param folder: the run's folder, begun (:meth:`RunFolder.begin`) or resumed; None records nothing
    """

    def __init__(self, folder: RunFolder | None = None):
        self.folder = folder
        self.run: BuiltRun | None = None
        self.completed = False

    def __enter__(self) -> "RunLifecycle":
        return self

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
        Write the run's final ``model.zip`` (any algorithm: ours, SB3's, sb3-contrib's) and, when its env is
        normalised, ``vecnormalize.pkl`` into the folder, each whole or absent: serialised in memory, then written to
        a temporary file in the folder and renamed over the target
        (:func:`~sb3_ddpg_ext.common.files.atomic_write_bytes`), since SB3's ``save`` and ``VecNormalize.save`` write
        in place. Call it inside the lifecycle: a full disk then marks the run failed, and the temporary file
        removed no longer takes the space that ``run.yml``'s ``failed`` needs.
        """
        if self.folder is None:
            raise RuntimeError("a run without a folder saves nothing")
        buffer = io.BytesIO()
        self.model.save(buffer)  # our DDPG writes its manifest into the zip (sb3_ddpg_ext.persistence.manifest)
        env = self.model.get_env()
        if isinstance(env, VecNormalize):
            atomic_write_bytes(self.folder.vecnormalize_file, pickle.dumps(env))  # what VecNormalize.save writes
        # The model last: a model.zip in the folder always has the statistics its observations were normalised by
        atomic_write_bytes(self.folder.model_file, buffer.getvalue())

    def complete(self, **results: Any) -> None:
        """:param results: the run's results, recorded under ``results`` with ``status: completed``"""
        if self.folder is not None:
            self.folder.complete(**results)
        self.completed = True

    def __exit__(
        self, exc_type: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        try:
            if error is not None and self.folder is not None:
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
