"""
The Zoo's ``-optimize`` for ``ddpg_ext``: its sampler and converter, both the package's one search space
(:mod:`sb3_ddpg_ext.config.space`, the one ``sb3-ddpg-ext tune`` searches).
"""

from typing import Any

from sb3_ddpg_ext.noise import make_action_noise

__all__ = ["convert_ddpg_ext_params", "sample_ddpg_ext_params"]


def convert_ddpg_ext_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn the parameters an Optuna trial sampled (``trial.params``) into ``ddpg_ext`` hyperparameters, in the form
    of a YAML entry (``noise_type``/``noise_std``, schedule strings), as the Zoo needs when it reloads a trial
    (``--storage ... --study-name ... --trial-id N``).

    The search space is the package's one (:mod:`sb3_ddpg_ext.config.space`, also ``sb3-ddpg-ext tune``'s): a
    stored parameter that is not one of its dimensions, or a value it cannot have (the study's database is input
    like any file), is refused before the Zoo sees it.

    :param sampled_params: the trial's parameters, as :func:`sample_ddpg_ext_params` names them
    :return: the hyperparameters (``noise_schedule: None`` for a constant schedule)
    :raises HyperparamsError: naming the parameter
    """
    from sb3_ddpg_ext.config.space import default_space

    her = any(name in sampled_params for name in ("n_sampled_goal", "goal_selection_strategy"))
    return default_space(her=her).to_overrides(sampled_params)


def sample_ddpg_ext_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    Optuna search space of ``ddpg_ext`` for the Zoo's ``-optimize``: the package's default space
    (:func:`sb3_ddpg_ext.config.space.default_space`, the one ``sb3-ddpg-ext tune`` searches), with HER's goal
    strategy when the entry uses HER.

    :param trial: the Optuna trial
    :param n_actions: the action dimension (for the noise)
    :param n_envs: number of envs
    :param additional_args: the Zoo's extras (``using_her_replay_buffer``, ``her_kwargs``)
    :return: constructor arguments for :class:`ZooDDPG` (noise as an object, as the Zoo's samplers return it)
    """
    from sb3_ddpg_ext.config.space import default_space

    space = default_space(her=bool(additional_args.get("using_her_replay_buffer")))
    space.suggest(trial)
    hyperparams = space.to_overrides(trial.params)
    if "replay_buffer_kwargs" in hyperparams:
        hyperparams["replay_buffer_kwargs"] = {
            **additional_args.get("her_kwargs", {}),
            **hyperparams["replay_buffer_kwargs"],
        }
    noise_type = hyperparams.pop("noise_type")
    noise_std = hyperparams.pop("noise_std")
    hyperparams["action_noise"] = make_action_noise(noise_type, noise_std, n_actions)
    return hyperparams
