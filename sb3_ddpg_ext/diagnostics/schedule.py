"""
When a periodic evaluation runs, and what its env sees: one rule for every evaluator of the package (``train``'s
:class:`~sb3_ddpg_ext.run.evaluation.AtomicEvalCallback`, ``compare``'s and ``train --diagnostics``'
:class:`~sb3_ddpg_ext.diagnostics.OverestimationCallback`, ``tune``'s trial evaluation).

**The schedule** (:class:`EvaluationSchedule`): an evaluation runs when the model's ``num_timesteps`` crosses a
multiple of ``eval_freq``, counted in env steps over all training envs whatever ``n_envs`` (with 3 envs and
``eval_freq=1000``: at steps 1002, 2001, 3000...), once per multiple crossed, never at the step training started from
(a resumed run evaluates at the next multiple after its checkpoint, as the uninterrupted run did). An evaluator may
skip the multiples crossed at or before a step (``tune``: ``learning_starts``, where the policy has not trained).

**Sync, then evaluate** (:func:`synced_eval_env`): an evaluation env built with ``VecNormalize`` (not updating its
statistics) first takes the training env's statistics, when both are normalised (SB3's ``sync_envs_normalization``,
through every wrapper: a ``VecFrameStack`` above ``VecNormalize`` included).
"""

from typing import Any

from stable_baselines3.common.vec_env import VecEnv, sync_envs_normalization, unwrap_vec_normalize

__all__ = ["EvaluationSchedule", "synced_eval_env"]


class EvaluationSchedule:
    """
    The evaluation schedule (see the module's documentation).

    :param eval_freq: env steps between evaluations, at least 1
    :param skip_until: the multiples crossed at or before this step evaluate nothing
    """

    def __init__(self, eval_freq: int, skip_until: int = 0):
        if eval_freq < 1:
            raise ValueError(f"eval_freq must be at least 1, got {eval_freq}")
        self.eval_freq = int(eval_freq)
        self.skip_until = int(skip_until)
        #: the next multiple of ``eval_freq`` to cross
        self.next_step = self.eval_freq

    def start(self, num_timesteps: int) -> None:
        """:param num_timesteps: the step training starts from (0, or a resumed run's checkpoint)"""
        self.next_step = (int(num_timesteps) // self.eval_freq + 1) * self.eval_freq

    def due(self, num_timesteps: int) -> bool:
        """
        :param num_timesteps: the model's step now (after a step of the vectorised env)
        :return: whether to evaluate now (the next multiple is then the one after ``num_timesteps``)
        """
        if num_timesteps < self.next_step:
            return False
        self.start(num_timesteps)
        return num_timesteps > self.skip_until


def synced_eval_env(model: Any, eval_env: VecEnv) -> VecEnv:
    """
    Give the evaluation env the training env's ``VecNormalize`` statistics (when both are normalised), then hand it
    back to evaluate on: ``evaluate_policy(model, synced_eval_env(model, env), ...)``.

    :param model: the algorithm (its ``get_env()`` is the training env)
    :param eval_env: the evaluation env, wrapped as the training env
    :return: ``eval_env``
    """
    train_env = model.get_env()
    if (
        train_env is not None
        and model.get_vec_normalize_env() is not None
        and unwrap_vec_normalize(eval_env) is not None
    ):
        sync_envs_normalization(train_env, eval_env)
    return eval_env
