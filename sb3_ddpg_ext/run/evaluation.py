"""
Evaluating a run's model: :func:`evaluate` (deterministic actions on the evaluation env, its normalisation synced
from the training env first), which ``train``'s final evaluation and ``tune``'s trials use, and
:class:`AtomicEvalCallback`, ``train``'s periodic evaluation with its files written whole or not at all.
"""

import io
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecNormalize, sync_envs_normalization

from sb3_ddpg_ext.common.files import atomic_write_bytes
from sb3_ddpg_ext.run.build import BuiltRun, make_env

__all__ = ["AtomicEvalCallback", "evaluate"]


def evaluate(
    run: BuiltRun, n_eval_episodes: int, fresh: bool = False, callback: Callable[..., Any] | None = None
) -> tuple[float, float]:
    """
    Evaluate a run's model with deterministic actions on its evaluation env (normalisation statistics synced from
    the training env first).

    :param run: the run (built with an evaluation env)
    :param n_eval_episodes: number of episodes, at least 1
    :param fresh: on a new evaluation env seeded ``seeds.eval_env``, not on the run's (which periodic evaluations
        have stepped): the final evaluation, which the saved model and the recorded seed reproduce
    :param callback: SB3's ``evaluate_policy`` callback, called with its locals (``done``, ``info``...) and globals
        after each step (tune reads the episodes' ``is_success`` there)
    :return: mean and std of the episodes' returns
    """
    if n_eval_episodes < 1:
        raise ValueError(f"n_eval_episodes must be at least 1, got {n_eval_episodes}")
    eval_env = make_env(run.config, n_envs=1, seed=run.seeds.eval_env, eval_env=True) if fresh else run.eval_env
    assert eval_env is not None
    try:
        train_env = run.model.get_env()
        if isinstance(eval_env, VecNormalize) and train_env is not None:
            sync_envs_normalization(train_env, eval_env)
        mean, std = cast(
            tuple[float, float],
            evaluate_policy(
                run.model, eval_env, n_eval_episodes=n_eval_episodes, deterministic=True, callback=callback
            ),
        )
    finally:
        if fresh:
            eval_env.close()
    return float(mean), float(std)


class AtomicEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback``, its files written whole or not at all: ``evaluations.npz`` (SB3 writes it in place with
    ``np.savez``: here under a temporary name, then renamed) and ``best_model.zip`` (through a buffer).
    """

    def _on_step(self) -> bool:
        if not (self.eval_freq > 0 and self.n_calls % self.eval_freq == 0):
            return super()._on_step()
        log_path, best_path, best = self.log_path, self.best_model_save_path, self.best_mean_reward
        tmp = None if log_path is None else os.path.join(os.path.dirname(log_path), f".{Path(log_path).name}.tmp")
        self.log_path, self.best_model_save_path = tmp, None  # type: ignore[assignment]
        try:
            result = super()._on_step()
            if tmp is not None and os.path.exists(f"{tmp}.npz"):
                os.replace(f"{tmp}.npz", f"{log_path}.npz")
            if best_path is not None and self.best_mean_reward > best:
                buffer = io.BytesIO()
                self.model.save(buffer)
                atomic_write_bytes(os.path.join(best_path, "best_model.zip"), buffer.getvalue())
        finally:
            self.log_path, self.best_model_save_path = log_path, best_path  # type: ignore[assignment]
            if tmp is not None and os.path.exists(f"{tmp}.npz"):
                os.unlink(f"{tmp}.npz")
        return result
