"""
Alias of :mod:`sb3_ddpg_ext.noise.exploration`, kept because the pickled ``data`` of models saved by releases 0.1.x
names ``sb3_ddpg_ext.exploration.ExplorationController`` (``tests/data/ddpg_v011.zip``).
"""

from sb3_ddpg_ext.noise.exploration import ExplorationController

__all__ = ["ExplorationController"]
