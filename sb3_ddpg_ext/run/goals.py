"""
Goal-conditioned tasks: envs whose observations are a ``Dict`` with ``observation``, ``achieved_goal`` and
``desired_goal`` (gymnasium-robotics' Fetch tasks, the ``GoalEnv`` interface that SB3's ``HerReplayBuffer`` reads),
and what ``compare`` and ``tune`` check about them before anything runs (:func:`check_goal_task`):

* HER (``replay_buffer_class: HerReplayBuffer``) relabels goals: it is for goal envs only;
* a goal env's run is judged by its success rate (the ``is_success`` key of the step info, which every Fetch task
  reports; the evaluations' ``success_rate``, :class:`sb3_ddpg_ext.diagnostics.EvaluationResult`): a goal env that
  does not report it is refused, since its runs could not be judged.

Each refusal is one :class:`~sb3_ddpg_ext.config.HyperparamsError` naming the env and the key, before a run folder
or a trial exists.
"""

from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_ddpg_ext.config import EntryConfig, HyperparamsError
from sb3_ddpg_ext.run.build import make_env

__all__ = ["GOAL_KEYS", "check_goal_task", "is_goal_space"]

#: The keys of a goal env's observations (those ``HerReplayBuffer`` reads).
GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")


def is_goal_space(space: spaces.Space) -> bool:
    """:return: whether ``space`` is a goal env's observation space (a ``Dict`` holding :data:`GOAL_KEYS`)"""
    return isinstance(space, spaces.Dict) and all(key in space.spaces for key in GOAL_KEYS)


def _uses_her(config: EntryConfig) -> bool:
    from stable_baselines3 import HerReplayBuffer

    buffer = config.model_kwargs.get("replay_buffer_class")
    return isinstance(buffer, type) and issubclass(buffer, HerReplayBuffer)


def check_goal_task(config: EntryConfig) -> bool:
    """
    Make the entry's env (one env, seed 0), reset it and take one step, and check the rules of the module's
    documentation.

    :param config: the checked entry
    :return: whether the env is a goal env
    :raises HyperparamsError: for HER on an env that is not a goal env, or a goal env whose step info has no
        ``is_success``
    """
    env = make_env(config, n_envs=1, seed=0)
    try:
        goal = is_goal_space(env.observation_space)
        if _uses_her(config) and not goal:
            raise HyperparamsError(
                f"HER needs a goal env (Dict observations with {', '.join(GOAL_KEYS)}); {config.env_id} observes "
                f"{env.observation_space}",
                config.file,
                config.entry,
                "replay_buffer_class",
            )
        if not goal:
            return False
        env.reset()
        space: Any = env.action_space
        if isinstance(space, spaces.Box):
            action = np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high)
        else:
            space.seed(0)
            action = space.sample()
        infos = env.step(np.array([action]))[3]
        if "is_success" not in infos[0]:
            raise HyperparamsError(
                f"{config.env_id} is a goal env (observations {', '.join(GOAL_KEYS)}) whose step info has no "
                "'is_success': its runs are judged by their success rate, so it must report one",
                config.file,
                config.entry,
            )
        return True
    finally:
        env.close()
