"""
Diagnostics usable in any training: estimators (Monte-Carlo returns, the critic's bias against them) and callbacks
(Q statistics of replay batches, overestimation along evaluation episodes). ``sb3-ddpg-ext train --diagnostics``
turns both callbacks on.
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

__all__ = [
    "EvaluationResult",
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
]
