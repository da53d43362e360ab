"""
Callbacks of the diagnostics, for any training with our DDPG, SB3's DDPG, TD3 and SAC, or sb3-contrib's TQC and
CrossQ.

* :class:`QStatsCallback`: every ``log_freq`` steps, Q of a batch sampled from the replay buffer: mean, min, max,
  a histogram (TensorBoard), Q of the policy's own action, and with twin critics (TD3, SAC, our DDPG with
  ``n_critics=2``) each critic's mean and the gap between them.
* :class:`OverestimationCallback`: every ``eval_freq`` env steps (the package's one schedule,
  :mod:`sb3_ddpg_ext.diagnostics.schedule`), deterministic episodes on an evaluation env, with the
  critic's ``Q(s_t, a_t)`` against the discounted return observed from ``s_t``
  (:func:`sb3_ddpg_ext.diagnostics.overestimation_bias`); it is also an evaluation (mean return over the episodes,
  and for a goal-conditioned env the success rate: the fraction of episodes whose last step's info says
  ``is_success``).

The critic's value (:func:`critic_value`) is the algorithm's ``critic`` and its first Q-network (``q1_forward``
where it has one): DDPG's only one, TD3's first (the one its actor follows), SAC's and CrossQ's first. TQC's critics
are distributional: each gives ``n_quantiles`` atoms, and its value is their mean over the quantiles and the critics
(the value its actor maximises; each critic's value is the mean over its own quantiles). With several critics, each
critic's bias and that of their minimum (what clipped double-Q bootstraps from; TQC's target instead drops the top
quantiles of the pooled atoms) are estimated too. The policy is evaluated in eval mode (``train(False)``, each
module's mode restored after): CrossQ's critics have batch renormalisation, whose running statistics a forward pass
in training mode would update, and which (without target networks) are its only statistics. SAC's, TQC's and
CrossQ's policies are stochastic: the critic is evaluated at the action the evaluation takes, the deterministic one
(the mean squashed by tanh), so their bias is that of the soft Q of the deterministic policy, which includes the
entropy bonus their targets carry.
"""

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from sb3_ddpg_ext.diagnostics.estimators import OverestimationEstimate, default_tail, overestimation_bias
from sb3_ddpg_ext.diagnostics.schedule import EvaluationSchedule, synced_eval_env

__all__ = [
    "EvaluationResult",
    "OverestimationCallback",
    "QStatsCallback",
    "critic_q_values",
    "critic_value",
    "eval_mode",
    "evaluate_with_q",
]

#: Formats a histogram is not written to (SB3's logger writes arrays to TensorBoard as histograms).
_NOT_HISTOGRAM_FORMATS = ("stdout", "log", "json", "csv")


def _critic(model: BaseAlgorithm) -> Any:
    critic = getattr(model, "critic", None)
    if not isinstance(critic, nn.Module):
        raise TypeError(f"{type(model).__name__} has no critic (expected DDPG, TD3, SAC, TQC or CrossQ)")
    return critic


@contextmanager
def eval_mode(module: nn.Module) -> Iterator[None]:
    """
    Run a block with ``module`` in eval mode (``train(False)``), then give each of its submodules the mode it had:
    batch (re)normalisation reads its running statistics and leaves them as they are, dropout is off.

    :param module: the policy (or any module)
    """
    modes = [(child, child.training) for child in module.modules()]
    module.train(False)
    try:
        yield
    finally:
        for child, mode in modes:
            child.training = mode


def critic_q_values(model: BaseAlgorithm, observations: Any, actions: th.Tensor) -> tuple[th.Tensor, ...]:
    """
    :param model: DDPG, TD3, SAC, TQC or CrossQ
    :param observations: a batch of (preprocessed) observations, as the replay buffer returns them
    :param actions: the batch's actions, scaled to [-1, 1] as the buffer stores them
    :return: each critic's Q, shape (batch,) each (one for DDPG, two for TD3, SAC and CrossQ by default; TQC: each
        critic's mean over its quantiles), evaluated in eval mode
    """
    critic = _critic(model)
    with th.no_grad(), eval_mode(critic):
        return _q_values(critic, observations, actions)


def _q_values(critic: Any, observations: Any, actions: th.Tensor) -> tuple[th.Tensor, ...]:
    """:func:`critic_q_values` in the mode the critic is in (the caller holds ``no_grad`` and :func:`eval_mode`)"""
    values = critic(observations, actions)
    if isinstance(values, th.Tensor):  # TQC's critic: one tensor (batch, n_critics, n_quantiles)
        return tuple(values.mean(dim=2).unbind(dim=1))
    return tuple(value.reshape(-1) for value in values)


def _value(model: BaseAlgorithm, values: tuple[th.Tensor, ...]) -> th.Tensor:
    """The critic's value from each critic's: the first's, or TQC's mean over its atoms (each critic holds as many
    quantiles, so that is the mean of the critics' means)."""
    if hasattr(_critic(model), "quantiles_total"):  # TQC's critic
        return th.stack(values).mean(dim=0)
    return values[0]


def critic_value(model: BaseAlgorithm, observations: Any, actions: th.Tensor) -> th.Tensor:
    """
    :param model: DDPG, TD3, SAC, TQC or CrossQ
    :param observations: a batch of (preprocessed) observations
    :param actions: the batch's actions, scaled to [-1, 1]
    :return: the critic's value of the bias (see the module's documentation: the first Q-network's, ``q1_forward``
        where the critic has one; TQC's mean over quantiles and critics), shape (batch,), in eval mode
    """
    critic = _critic(model)
    with th.no_grad(), eval_mode(critic):
        return _critic_value(model, critic, observations, actions)


def _critic_value(model: BaseAlgorithm, critic: Any, observations: Any, actions: th.Tensor) -> th.Tensor:
    """:func:`critic_value` in the mode the critic is in (the caller holds ``no_grad`` and :func:`eval_mode`)"""
    if hasattr(critic, "q1_forward"):  # DDPG, TD3, SAC: their first Q-network alone
        return critic.q1_forward(observations, actions).reshape(-1)  # type: ignore[no-any-return]
    return _value(model, _q_values(critic, observations, actions))


class QStatsCallback(BaseCallback):
    """
    Log Q statistics of sampled replay batches under ``diagnostics/``: ``q_mean``, ``q_min``, ``q_max`` (of the
    critic's value, :func:`critic_value`), ``q_policy_mean`` (Q of the policy's deterministic action),
    ``q_histogram`` (TensorBoard only); with twin critics ``q1_mean``, ``q2_mean``... (each critic's),
    ``critic_gap_mean`` (mean of Q1 - Q2), ``critic_gap_abs_mean`` and ``q_min_critics_mean`` (mean of min(Q1, Q2),
    what TD3's, SAC's and CrossQ's targets use).

    :param log_freq: every this many calls (steps of the vectorised env)
    :param batch_size: size of the sampled batch (default: the model's)
    :param histogram: also record the histogram
    """

    def __init__(self, log_freq: int = 1000, batch_size: int | None = None, histogram: bool = True, verbose: int = 0):
        super().__init__(verbose)
        if log_freq < 1:
            raise ValueError(f"log_freq must be at least 1, got {log_freq}")
        self.log_freq = log_freq
        self.batch_size = batch_size
        self.histogram = histogram
        self.last: dict[str, float] = {}

    def _on_step(self) -> bool:
        if self.n_calls % self.log_freq == 0:
            self.record()
        return True

    def record(self) -> dict[str, float]:
        """Sample a batch and record its statistics now; :return: the scalars recorded (empty: buffer too small)"""
        model: Any = self.model
        buffer = getattr(model, "replay_buffer", None)
        batch_size = self.batch_size or getattr(model, "batch_size", 256)
        if buffer is None or buffer.size() < 1:
            return {}
        batch = buffer.sample(min(batch_size, buffer.size()), env=getattr(model, "_vec_normalize_env", None))
        values = critic_q_values(model, batch.observations, batch.actions)
        with th.no_grad(), eval_mode(model.policy):
            policy_actions = model.policy._predict(batch.observations, deterministic=True)
        q_policy = critic_value(model, batch.observations, policy_actions)
        q1 = _value(model, values)
        stats = {
            "q_mean": float(q1.mean()),
            "q_min": float(q1.min()),
            "q_max": float(q1.max()),
            "q_policy_mean": float(q_policy.mean()),
        }
        if len(values) >= 2:
            stats.update({f"q{i}_mean": float(value.mean()) for i, value in enumerate(values, start=1)})
            gap = values[0] - values[1]
            stats["critic_gap_mean"] = float(gap.mean())
            stats["critic_gap_abs_mean"] = float(gap.abs().mean())
            stats["q_min_critics_mean"] = float(th.min(values[0], values[1]).mean())
        for key, value in stats.items():
            self.logger.record(f"diagnostics/{key}", value)
        if self.histogram:
            self.logger.record("diagnostics/q_histogram", q1.detach().cpu(), exclude=_NOT_HISTOGRAM_FORMATS)
        self.last = stats
        return stats


class EvaluationResult(dict):
    """One evaluation: ``step``, ``mean_return``, ``std_return``, ``returns``, ``lengths``, ``success_rate`` (the
    fraction of the episodes whose last info says ``is_success``, in [0, 1]; None where the env does not report it
    for every episode), the bias estimate's fields (``bias``, ``normalised_bias``, ``mean_q``,
    ``mean_discounted_return``, ``n_bias_states``) and ``time`` (seconds the evaluation took); with several critics
    also ``critic_biases`` and ``critic_mean_qs`` (one per critic) and ``min_critics_bias`` (the bias of their
    minimum)."""


def evaluate_with_q(
    model: BaseAlgorithm, env: VecEnv, n_episodes: int, gamma: float | None = None, tail: int | None = None
) -> EvaluationResult:
    """
    Run deterministic episodes on ``env`` (one env) and estimate the critic's bias along them.

    :param model: DDPG, TD3, SAC, TQC or CrossQ
    :param env: the evaluation env, a VecEnv with one env (a Monitor inside gives the returns, as
        ``evaluate_policy``; the last info of each episode its ``is_success``)
    :param n_episodes: episodes, at least 1
    :param gamma: discount of the observed returns (default: the model's)
    :param tail: states left out at the end of truncated episodes (default: :func:`default_tail` of ``gamma``)
    :return: the evaluation (``step`` is the model's ``num_timesteps``)
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be at least 1, got {n_episodes}")
    if env.num_envs != 1:
        raise ValueError(f"the evaluation env must have one env, got {env.num_envs}")
    gamma = float(getattr(model, "gamma", 0.99) if gamma is None else gamma)
    tail = default_tail(gamma) if tail is None else tail
    critic = _critic(model)
    n_critics = int(getattr(critic, "n_critics", 1))
    per_critic_q: list[list[float]] = [[] for _ in range(n_critics)] if n_critics > 1 else []
    start = time.perf_counter()
    q_values: list[float] = []
    rewards: list[float] = []
    ends: list[bool] = []
    truncated: list[bool] = []
    returns: list[float] = []
    lengths: list[int] = []
    successes: list[bool | None] = []
    obs = env.reset()
    episode_return, episode_length = 0.0, 0
    # Eval mode is entered once for the whole evaluation: entered at every step (it walks every module of the policy
    # to save and set its mode) it took more than half of an evaluation's time; the env's step does not touch it.
    with th.no_grad(), eval_mode(model.policy), eval_mode(critic):
        while len(returns) < n_episodes:
            action, _ = model.predict(obs, deterministic=True)  # type: ignore[arg-type]
            scaled = model.policy.scale_action(action) if hasattr(model.policy, "scale_action") else action
            obs_tensor, _ = model.policy.obs_to_tensor(obs)  # type: ignore[arg-type]
            action_tensor = th.as_tensor(np.asarray(scaled), dtype=th.float32, device=model.device)
            q_values.append(float(_critic_value(model, critic, obs_tensor, action_tensor)[0]))
            if per_critic_q:
                for kept, q in zip(per_critic_q, _q_values(critic, obs_tensor, action_tensor)):
                    kept.append(float(q[0]))
            obs, reward, done, infos = env.step(action)
            rewards.append(float(reward[0]))
            episode_return += float(reward[0])
            episode_length += 1
            ends.append(bool(done[0]))
            truncated.append(bool(done[0]) and bool(infos[0].get("TimeLimit.truncated", False)))
            if done[0]:
                monitor = infos[0].get("episode")
                returns.append(float(monitor["r"]) if monitor is not None else episode_return)
                lengths.append(int(monitor["l"]) if monitor is not None else episode_length)
                success = infos[0].get("is_success")
                successes.append(None if success is None else bool(success))
                episode_return, episode_length = 0.0, 0
    estimate: OverestimationEstimate = overestimation_bias(q_values, rewards, gamma, ends, truncated, tail=tail)
    twin: dict[str, Any] = {}
    if per_critic_q:
        per_critic = [overestimation_bias(qs, rewards, gamma, ends, truncated, tail=tail) for qs in per_critic_q]
        lowest = overestimation_bias(np.min(per_critic_q, axis=0), rewards, gamma, ends, truncated, tail=tail)
        twin = dict(
            critic_biases=[e.bias for e in per_critic],
            critic_mean_qs=[e.mean_q for e in per_critic],
            min_critics_bias=lowest.bias,
        )
    return EvaluationResult(
        step=int(model.num_timesteps),
        mean_return=float(np.mean(returns)),
        std_return=float(np.std(returns)),
        returns=returns,
        lengths=lengths,
        success_rate=None if None in successes else sum(map(bool, successes)) / len(successes),
        bias=estimate.bias,
        normalised_bias=estimate.normalised_bias,
        mean_q=estimate.mean_q,
        mean_discounted_return=estimate.mean_return,
        n_bias_states=estimate.n_states,
        time=time.perf_counter() - start,
        **twin,
    )


class OverestimationCallback(BaseCallback):
    """
    Every ``eval_freq`` env steps (:class:`~sb3_ddpg_ext.diagnostics.schedule.EvaluationSchedule`: when
    ``num_timesteps`` crosses a multiple of ``eval_freq``) and at the end of training (when the last evaluation was
    earlier), evaluate the policy deterministically on ``eval_env`` (its normalisation synced first) and estimate the
    critic's bias along those episodes; record ``diagnostics/overestimation_bias``,
    ``diagnostics/overestimation_bias_normalised``, ``diagnostics/eval_q_mean``, ``diagnostics/eval_discounted_return``,
    ``eval/mean_reward`` and (goal-conditioned envs) ``eval/success_rate``; with several critics also
    ``diagnostics/overestimation_bias_q1``, ``..._q2``... (each critic's), ``diagnostics/eval_q1_mean``...,
    ``diagnostics/overestimation_bias_min_critics`` (of their minimum) and ``diagnostics/eval_q_gap`` (Q1 - Q2).

    :param eval_env: the evaluation env (one env), or a function that builds it (called when training starts)
    :param eval_freq: every this many env steps (over all training envs)
    :param n_eval_episodes: episodes per evaluation
    :param tail: see :func:`evaluate_with_q`
    :param on_evaluation: called with each :class:`EvaluationResult`
    :param eval_at_end: also evaluate when training ends, unless the last evaluation was at that step
    """

    def __init__(
        self,
        eval_env: "VecEnv | Callable[[], VecEnv]",
        eval_freq: int = 10_000,
        n_eval_episodes: int = 10,
        tail: int | None = None,
        on_evaluation: Callable[[EvaluationResult], None] | None = None,
        eval_at_end: bool = True,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if eval_freq < 1:
            raise ValueError(f"eval_freq must be at least 1, got {eval_freq}")
        self._eval_env_source = eval_env
        self.eval_env: VecEnv | None = eval_env if isinstance(eval_env, VecEnv) else None
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.tail = tail
        self.on_evaluation = on_evaluation
        self.eval_at_end = eval_at_end
        self.evaluations: list[EvaluationResult] = []
        self.schedule = EvaluationSchedule(eval_freq)

    def _init_callback(self) -> None:
        if self.eval_env is None:
            assert callable(self._eval_env_source)
            self.eval_env = self._eval_env_source()

    def _on_training_start(self) -> None:
        self.schedule.start(self.num_timesteps)  # the model's step: a resumed run's next multiple, not its first

    def _on_step(self) -> bool:
        if self.schedule.due(self.num_timesteps):
            self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.eval_at_end and (not self.evaluations or self.evaluations[-1]["step"] != self.num_timesteps):
            self.evaluate()

    def evaluate(self) -> EvaluationResult:
        """Evaluate now; :return: the evaluation (also appended to ``evaluations``)"""
        assert self.eval_env is not None, "the callback is not initialised"
        eval_env = synced_eval_env(self.model, self.eval_env)
        result = evaluate_with_q(self.model, eval_env, self.n_eval_episodes, tail=self.tail)
        self.evaluations.append(result)
        self.logger.record("eval/mean_reward", result["mean_return"])
        if result["success_rate"] is not None:
            self.logger.record("eval/success_rate", result["success_rate"])
        self.logger.record("diagnostics/overestimation_bias", result["bias"])
        self.logger.record("diagnostics/overestimation_bias_normalised", result["normalised_bias"])
        self.logger.record("diagnostics/eval_q_mean", result["mean_q"])
        self.logger.record("diagnostics/eval_discounted_return", result["mean_discounted_return"])
        if "critic_biases" in result:
            for i, (bias, mean_q) in enumerate(zip(result["critic_biases"], result["critic_mean_qs"]), start=1):
                self.logger.record(f"diagnostics/overestimation_bias_q{i}", bias)
                self.logger.record(f"diagnostics/eval_q{i}_mean", mean_q)
            self.logger.record("diagnostics/overestimation_bias_min_critics", result["min_critics_bias"])
            self.logger.record("diagnostics/eval_q_gap", result["critic_mean_qs"][0] - result["critic_mean_qs"][1])
        if self.verbose:
            print(
                f"step {result['step']}: return {result['mean_return']:.1f} +/- {result['std_return']:.1f}, "
                f"Q bias {result['bias']:.2f} ({result['normalised_bias']:+.1%})"
            )
        if self.on_evaluation is not None:
            self.on_evaluation(result)
        return result
