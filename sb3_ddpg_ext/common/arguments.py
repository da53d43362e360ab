"""
Alias of :mod:`sb3_ddpg_ext.ddpg_arguments`, DDPG's own argument checks, kept because 0.2.0's CHANGELOG names this
path (``sb3_ddpg_ext.arguments`` -> ``sb3_ddpg_ext.common.arguments``).
"""

from sb3_ddpg_ext.ddpg_arguments import (
    MAX_N_CRITICS,
    MAX_POLICY_DELAY,
    MAX_TARGET_NOISE,
    ForeignPolicyError,
    UnsupportedActionSpaceError,
    check_action_space,
    check_ddpg_arguments,
    check_policy_kwargs,
    check_train_freq,
    foreign_policy_message,
)

__all__ = [
    "MAX_N_CRITICS",
    "MAX_POLICY_DELAY",
    "MAX_TARGET_NOISE",
    "ForeignPolicyError",
    "UnsupportedActionSpaceError",
    "check_action_space",
    "check_ddpg_arguments",
    "check_policy_kwargs",
    "check_train_freq",
    "foreign_policy_message",
]
