"""
Diagnostics usable in any training: estimators (Monte-Carlo returns, the critic's bias against them), callbacks
(Q statistics of replay batches, overestimation along evaluation episodes) and the one schedule of periodic
evaluations with its "sync, then evaluate" (:mod:`~sb3_ddpg_ext.diagnostics.schedule`, which every evaluator of the
package follows). ``sb3-ddpg-ext train --diagnostics`` turns both callbacks on.
"""

from sb3_ddpg_ext.diagnostics.callbacks import (
    EvaluationResult,
    OverestimationCallback,
    QStatsCallback,
    critic_q_values,
    critic_value,
    eval_mode,
    evaluate_with_q,
)
from sb3_ddpg_ext.diagnostics.estimators import (
    OverestimationEstimate,
    default_tail,
    discounted_returns,
    overestimation_bias,
)
from sb3_ddpg_ext.diagnostics.schedule import EvaluationSchedule, synced_eval_env

__all__ = [
    "EvaluationResult",
    "EvaluationSchedule",
    "OverestimationCallback",
    "OverestimationEstimate",
    "QStatsCallback",
    "critic_q_values",
    "critic_value",
    "default_tail",
    "discounted_returns",
    "eval_mode",
    "evaluate_with_q",
    "overestimation_bias",
    "synced_eval_env",
]
