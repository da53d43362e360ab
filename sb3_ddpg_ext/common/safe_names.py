"""
Alias of :mod:`sb3_ddpg_ext.literals.safe_names`, the module's path in 0.2.0 (``CHANGELOG.md``): the names the safe
parser knows include the schedules, so they moved above them.
"""

from sb3_ddpg_ext.literals.safe_names import SAFE_NAMES, names_help, safe_tables

__all__ = ["SAFE_NAMES", "names_help", "safe_tables"]
