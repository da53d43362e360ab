"""The old import path of the fast update, now the package :mod:`sb3_ddpg_ext.fast`: its public names."""

from sb3_ddpg_ext.fast import (
    SINGLE_THREAD_MFLOP,
    Batch,
    FastMLPUpdate,
    UpdateSettings,
    get_fast_update,
    unsupported_reason,
)

__all__ = ["SINGLE_THREAD_MFLOP", "Batch", "FastMLPUpdate", "UpdateSettings", "get_fast_update", "unsupported_reason"]
