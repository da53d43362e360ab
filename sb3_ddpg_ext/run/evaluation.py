"""
Evaluating a run's model: :func:`evaluate` (deterministic actions on the evaluation env, its normalisation synced
from the training env first), which ``train``'s final evaluation and ``tune``'s trials use, and
:class:`AtomicEvalCallback`, ``train``'s periodic evaluation with its files written whole or not at all. Both follow
the package's one rule of periodic evaluation and of syncing (:mod:`sb3_ddpg_ext.diagnostics.schedule`).
"""

import io
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_ddpg_ext.common.files import atomic_write_bytes
from sb3_ddpg_ext.diagnostics.schedule import EvaluationSchedule, synced_eval_env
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
        mean, std = cast(
            tuple[float, float],
            evaluate_policy(
                run.model,
                synced_eval_env(run.model, eval_env),
                n_eval_episodes=n_eval_episodes,
                deterministic=True,
                callback=callback,
            ),
        )
    finally:
        if fresh:
            eval_env.close()
    return float(mean), float(std)


class AtomicEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback`` on the package's schedule, its files written whole or not at all: it evaluates when
    ``num_timesteps`` crosses a multiple of ``eval_freq``, in env steps whatever the number of training envs
    (:class:`~sb3_ddpg_ext.diagnostics.schedule.EvaluationSchedule`; SB3's counts calls, ``eval_freq`` of them), and
    writes ``evaluations.npz`` (SB3 writes it in place with ``np.savez``: here under a temporary name, then renamed)
    and ``best_model.zip`` (through a buffer). Its arguments are ``EvalCallback``'s.
    """

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.schedule = EvaluationSchedule(max(self.eval_freq, 1))

    def _on_training_start(self) -> None:
        super()._on_training_start()
        self.schedule.start(self.num_timesteps)  # the model's step: a resumed run's next multiple, not its first

    def _on_step(self) -> bool:
        if not (self.eval_freq > 0 and self.schedule.due(self.num_timesteps)):
            return True  # what EvalCallback returns between evaluations
        log_path, best_path, best = self.log_path, self.best_model_save_path, self.best_mean_reward
        tmp = None if log_path is None else os.path.join(os.path.dirname(log_path), f".{Path(log_path).name}.tmp")
        self.log_path, self.best_model_save_path = tmp, None  # type: ignore[assignment]
        eval_freq, self.eval_freq = self.eval_freq, 1  # SB3's check (n_calls % eval_freq == 0) passes this call
        try:
            result = super()._on_step()
            if tmp is not None and os.path.exists(f"{tmp}.npz"):
                os.replace(f"{tmp}.npz", f"{log_path}.npz")
            if best_path is not None and self.best_mean_reward > best:
                buffer = io.BytesIO()
                self.model.save(buffer)
                atomic_write_bytes(os.path.join(best_path, "best_model.zip"), buffer.getvalue())
        finally:
            self.eval_freq = eval_freq
            self.log_path, self.best_model_save_path = log_path, best_path  # type: ignore[assignment]
            if tmp is not None and os.path.exists(f"{tmp}.npz"):
                os.unlink(f"{tmp}.npz")
        return result
