"""
Environment ids: making sure one is registered in Gymnasium (robotics envs are registered on demand) and naming the
package an env needs when it is not installed.
"""

import difflib
import importlib

import gymnasium as gym

from sb3_ddpg_ext.common.errors import HyperparamsError

__all__ = ["ENV_PACKAGES", "ensure_env_registered", "missing_env_dependency"]

#: Packages whose import registers more environments (tried, in order, for an id that is not registered).
ENV_PACKAGES = ("gymnasium_robotics",)


def ensure_env_registered(env_id: str) -> None:
    """
    Make sure ``env_id`` is in Gymnasium's registry, importing :data:`ENV_PACKAGES` (Fetch and other robotics
    envs) when it is not.

    :param env_id: the environment id
    :raises HyperparamsError: for an id no installed package registers, suggesting the closest one
    """
    if env_id in gym.envs.registry:
        return
    for module in ENV_PACKAGES:
        try:
            package = importlib.import_module(module)
        except ImportError:
            continue
        gym.register_envs(package)
        if env_id in gym.envs.registry:
            return
    close = difflib.get_close_matches(env_id, list(gym.envs.registry), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise HyperparamsError(f"unknown env id {env_id!r}: it is not registered in Gymnasium{hint}")


def missing_env_dependency(env_id: str) -> str | None:
    """
    The package an env needs and that is not installed (``"mujoco"``, ``"box2d"``, ``"gymnasium_robotics"``).

    :param env_id: the environment id
    :return: the missing package, or None when the env can be created
    """
    try:
        ensure_env_registered(env_id)
    except HyperparamsError:
        return (
            "gymnasium_robotics" if env_id.startswith(("Fetch", "HandManipulate", "AntMaze", "PointMaze")) else env_id
        )
    entry_point = str(gym.envs.registry[env_id].entry_point)
    needs = []
    if "mujoco" in entry_point or "gymnasium_robotics" in entry_point:
        needs.append("mujoco")
    if "box2d" in entry_point:
        needs.append("Box2D")
    for module in needs:
        try:
            importlib.import_module(module)
        except ImportError:
            return module.lower()
    return None
