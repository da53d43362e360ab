"""
Alias of :mod:`sb3_ddpg_ext.literals.safe_eval`, the module's path in 0.2.0 (``CHANGELOG.md``): the safe parser moved
above the schedules, which its names include.
"""

from sb3_ddpg_ext.literals.safe_eval import MAX_EXPRESSION_CHARS, MAX_EXPRESSION_DEPTH, safe_eval, suggest

__all__ = ["MAX_EXPRESSION_CHARS", "MAX_EXPRESSION_DEPTH", "safe_eval", "suggest"]
