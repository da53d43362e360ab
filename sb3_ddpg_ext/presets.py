"""
Named, documented configurations: ``get_preset(name, action_space)`` returns ``(algorithm class, kwargs)``.

==============  ==================  ==========================================================================
name            algorithm           settings
==============  ==================  ==========================================================================
``ddpg``        ``sb3_ddpg_ext``    SB3's DDPG defaults: lr 1e-3, buffer 1e6, batch 256, tau 0.005, gamma 0.99,
                DDPG                learning starts at 100 steps, [400, 300], no action noise
``ddpg-paper``  ``sb3_ddpg_ext``    Lillicrap et al. 2015: actor lr 1e-4, critic lr 1e-3, critic weight decay
                DDPG                1e-2, gamma 0.99, tau 1e-3, batch 64, buffer 1e6, [400, 300] with the action
                                    entering the critic at its second layer, output layers initialised in
                                    [-3e-3, 3e-3], Ornstein-Uhlenbeck noise theta 0.15 sigma 0.2
``td3``         SB3 ``TD3``         SB3's TD3 defaults with the TD3 paper's Gaussian exploration noise, std 0.1
``sac``         SB3 ``SAC``         SB3's SAC defaults (lr 3e-4, [256, 256], automatic entropy coefficient)
``sb3-ddpg``    SB3 ``DDPG``        ``stable_baselines3.DDPG`` itself with its defaults (the ``ddpg`` preset's
                                    settings on SB3's implementation): the baseline our DDPG is compared to
``tqc``         sb3-contrib         sb3-contrib's TQC defaults (Kuznetsov et al. 2020): lr 3e-4, buffer 1e6,
                ``TQC``             batch 256, tau 0.005, gamma 0.99, learning starts at 100 steps, [256, 256],
                                    2 critics of 25 quantiles, the top 2 of each dropped from the target,
                                    automatic entropy coefficient
``crossq``      sb3-contrib         sb3-contrib's CrossQ defaults (Bhatt et al. 2024): lr 1e-3, buffer 1e6,
                ``CrossQ``          batch 256, gamma 0.99, learning starts at 100 steps, no target networks,
                                    batch renormalisation, actor [256, 256], 2 critics [1024, 1024], actor and
                                    entropy coefficient updated every 3 critic steps, Adam betas (0.5, 0.999)
==============  ==================  ==========================================================================

The sb3-contrib presets need ``sb3-contrib`` (the ``compare`` extra). CrossQ has no ``MultiInputPolicy``: it cannot
run on the Dict observations of a goal env (Fetch); TQC can, with HER. CrossQ's [1024, 1024] critics are costly on a
CPU (about 6.6 env steps/s on one EPYC thread, DESIGN.md): ``--override 'policy_kwargs=dict(net_arch=[256, 256])'``
or the ``zoo-crossq`` method (the Zoo's smaller entries) where that matters.

**The ladder from DDPG to TD3** (Fujimoto et al. 2018, the ablation of its section 6.1): each rung is our DDPG with
TD3's base settings (those of the ``td3`` preset: lr 1e-3, buffer 1e6, batch 256, tau 0.005, gamma 0.99, learning
starts at 100 steps, [400, 300], Gaussian exploration noise of std 0.1) and one of TD3's three changes, or all three;
so only that change differs between two rungs, and ``ladder-td3`` is the ``td3`` preset on our (fast) update.

=================  =================================  =====================================================
name               change to DDPG                     options
=================  =================================  =====================================================
``ladder-ddpg``    none: DDPG with TD3's settings     ``n_critics=1``, ``policy_delay=1``, no target noise
``ladder-cdq``     + clipped double-Q                 ``policy_kwargs=dict(n_critics=2)``
``ladder-delay``   + delayed policy updates           ``policy_delay=2``
``ladder-smooth``  + target policy smoothing          ``target_policy_noise=0.2``, ``target_noise_clip=0.5``
``ladder-td3``     all three: TD3                     the three above
=================  =================================  =====================================================

``sb3-ddpg-ext compare --presets ladder-ddpg,ladder-cdq,ladder-delay,ladder-smooth,ladder-td3,td3,sac`` runs the
ladder beside SB3's TD3 and SAC (with ``--diagnostics``, each method's critic overestimation too); see
``docs/algorithm.rst``.

Each preset is written in the form of a YAML entry (the keys of ``hyperparams/ddpg_ext.yml``, without the env's
setup) and built by the same reader, :func:`sb3_ddpg_ext.config.parse_entry`: a preset, a YAML entry and a
preset applied to a YAML entry (:func:`apply_preset`, what ``sb3-ddpg-ext train --preset`` does) all reach the
algorithm by one path.

Not reproduced from the DDPG paper: batch normalisation (the paper normalises the state input and the layers before
the action input); ``policy_kwargs=dict(layer_norm=True)`` is the package's alternative, off in the preset.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_ddpg_ext.common.seeding import Seeds
from sb3_ddpg_ext.config import ZooConfig, parse_entry

__all__ = ["PRESETS", "Preset", "apply_preset", "get_preset", "list_presets"]

#: Keys of a YAML entry that describe the env and the run rather than the algorithm: :func:`apply_preset` keeps them
#: from the entry (``policy`` and the replay buffer too, which depend on the observation space: Dict, HER).
ENV_SETUP_KEYS = (
    "n_timesteps",
    "n_envs",
    "normalize",
    "env_wrapper",
    "vec_env_wrapper",
    "frame_stack",
    "env_kwargs",
    "monitor_kwargs",
    "callback",
    "policy",
    "replay_buffer_class",
    "replay_buffer_kwargs",
)


@dataclass(frozen=True)
class Preset:
    """
    A named configuration.

    :param name: the preset's name
    :param algo: the algorithm key (``"ddpg_ext"``, ``"td3"``, ``"sac"``, ``"sb3-ddpg"``, ``"tqc"``, ``"crossq"``)
    :param summary: one line on what it is
    :param reference: where the settings come from
    :param hyperparams: the settings, as keys of a YAML entry (``noise_type``/``noise_std``, strings for
        ``policy_kwargs`` allowed)
    """

    name: str
    algo: str
    summary: str
    reference: str
    hyperparams: Mapping[str, Any]


def _preset(name: str, algo: str, summary: str, reference: str, **hyperparams: Any) -> Preset:
    return Preset(name, algo, summary, reference, MappingProxyType(hyperparams))


#: The constructor defaults SB3 2.x gives DDPG and TD3 (and our DDPG), shared by the presets that use them.
_SB3_DEFAULTS: dict[str, Any] = dict(
    learning_rate=1e-3, buffer_size=1_000_000, learning_starts=100, batch_size=256, tau=0.005, gamma=0.99
)
_ONE_STEP = dict(train_freq=1, gradient_steps=1)
#: TD3's base settings (SB3's TD3 defaults, the TD3 paper's exploration noise), shared by the rungs of the ladder.
_TD3_BASE: dict[str, Any] = dict(**_SB3_DEFAULTS, **_ONE_STEP, noise_type="normal", noise_std=0.1)
_CDQ = {"policy_kwargs": {"net_arch": [400, 300], "n_critics": 2}}
_DELAY = {"policy_delay": 2}
_SMOOTH = {"target_policy_noise": 0.2, "target_noise_clip": 0.5}
_TD3_PAPER = "Fujimoto et al. 2018, Addressing function approximation error in actor-critic methods"
_LADDER: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("ladder-ddpg", "DDPG with TD3's base settings: the ladder's first rung", {}),
    ("ladder-cdq", "DDPG + clipped double-Q (two critics, min in the target)", _CDQ),
    ("ladder-delay", "DDPG + delayed policy updates (actor and targets every 2 critic steps)", _DELAY),
    ("ladder-smooth", "DDPG + target policy smoothing (noise 0.2 clipped at 0.5)", _SMOOTH),
    ("ladder-td3", "DDPG + all three changes: TD3 on our update", {**_CDQ, **_DELAY, **_SMOOTH}),
)

#: The presets by name.
PRESETS: Mapping[str, Preset] = MappingProxyType(
    {
        preset.name: preset
        for preset in (
            _preset(
                "ddpg",
                "ddpg_ext",
                "SB3's DDPG defaults (no action noise)",
                "stable_baselines3.DDPG's constructor defaults, SB3 2.x",
                **_SB3_DEFAULTS,
                **_ONE_STEP,
                policy_kwargs={"net_arch": [400, 300]},
            ),
            _preset(
                "ddpg-paper",
                "ddpg_ext",
                "the DDPG paper's settings (without batch normalisation)",
                "Lillicrap et al. 2015, Continuous control with deep reinforcement learning, section 7",
                learning_rate=1e-3,
                actor_learning_rate=1e-4,
                critic_learning_rate=1e-3,
                critic_weight_decay=1e-2,
                gamma=0.99,
                tau=1e-3,
                batch_size=64,
                buffer_size=1_000_000,
                learning_starts=100,
                train_freq=1,
                gradient_steps=1,
                noise_type="ornstein-uhlenbeck",  # theta 0.15 is the default of sb3_ddpg_ext.noise.OUNoise
                noise_std=0.2,
                policy_kwargs={"net_arch": [400, 300], "critic_action_layer": 1, "output_layer_init": 3e-3},
            ),
            _preset(
                "td3",
                "td3",
                "SB3's TD3 defaults with Gaussian exploration noise of std 0.1",
                "stable_baselines3.TD3's defaults; noise from Fujimoto et al. 2018, Addressing function "
                "approximation error in actor-critic methods",
                **_SB3_DEFAULTS,
                policy_delay=2,
                target_policy_noise=0.2,
                target_noise_clip=0.5,
                noise_type="normal",
                noise_std=0.1,
                policy_kwargs={"net_arch": [400, 300]},
            ),
            _preset(
                "sac",
                "sac",
                "SB3's SAC defaults",
                "stable_baselines3.SAC's defaults (Haarnoja et al. 2018)",
                learning_rate=3e-4,
                buffer_size=1_000_000,
                learning_starts=100,
                batch_size=256,
                tau=0.005,
                gamma=0.99,
                ent_coef="auto",
                policy_kwargs={"net_arch": [256, 256]},
            ),
            _preset(
                "sb3-ddpg",
                "sb3-ddpg",
                "stable_baselines3.DDPG with its defaults (no action noise): the baseline",
                "stable_baselines3.DDPG's constructor defaults, SB3 2.x (the same values as the 'ddpg' preset)",
                **_SB3_DEFAULTS,
                **_ONE_STEP,
                policy_kwargs={"net_arch": [400, 300]},
            ),
            _preset(
                "tqc",
                "tqc",
                "sb3-contrib's TQC defaults",
                "sb3_contrib.TQC's defaults (Kuznetsov et al. 2020, Controlling overestimation bias with truncated "
                "mixture of continuous distributional quantile critics)",
                learning_rate=3e-4,
                buffer_size=1_000_000,
                learning_starts=100,
                batch_size=256,
                tau=0.005,
                gamma=0.99,
                ent_coef="auto",
                top_quantiles_to_drop_per_net=2,
                policy_kwargs={"net_arch": [256, 256], "n_quantiles": 25, "n_critics": 2},
            ),
            _preset(
                "crossq",
                "crossq",
                "sb3-contrib's CrossQ defaults (critics [1024, 1024])",
                "sb3_contrib.CrossQ's defaults (Bhatt et al. 2024, CrossQ: batch normalization in deep reinforcement "
                "learning for greater sample efficiency and simplicity)",
                learning_rate=1e-3,
                buffer_size=1_000_000,
                learning_starts=100,
                batch_size=256,
                gamma=0.99,
                ent_coef="auto",
                policy_delay=3,
                policy_kwargs={"net_arch": {"pi": [256, 256], "qf": [1024, 1024]}, "n_critics": 2},
            ),
            *(
                _preset(
                    name,
                    "ddpg_ext",
                    summary,
                    f"{_TD3_PAPER}, section 6.1 (ablation); stable_baselines3.TD3's defaults",
                    **{**_TD3_BASE, "policy_kwargs": {"net_arch": [400, 300]}, **change},
                )
                for name, summary, change in _LADDER
            ),
        )
    }
)


def list_presets() -> list[str]:
    """:return: the presets' names"""
    return list(PRESETS)


def _lookup(name: str) -> Preset:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}: expected one of {list_presets()}")
    return PRESETS[name]


def preset_config(name: str, env_id: str = "Pendulum-v1", policy: str = "MlpPolicy", n_timesteps: int = 1) -> ZooConfig:
    """
    A preset as a checked :class:`~sb3_ddpg_ext.config.ZooConfig` (the form every entry point builds from).

    :param name: the preset
    :param env_id: the env it is for (named in the config; not created)
    :param policy: the policy (``"MultiInputPolicy"`` for Dict observations)
    :param n_timesteps: the training budget recorded in the config
    :return: the config
    """
    preset = _lookup(name)
    entry = {"n_timesteps": n_timesteps, "policy": policy, **preset.hyperparams}
    return parse_entry(entry, env_id, algo=preset.algo, file=f"preset '{name}'", entry=env_id)


def get_preset(
    name: str,
    action_space: spaces.Space | None = None,
    policy: str = "MlpPolicy",
    n_envs: int = 1,
    seed: int | None = None,
) -> tuple[type[BaseAlgorithm], dict[str, Any]]:
    """
    The algorithm class and constructor arguments of a preset: ``algo_class(env=env, **kwargs)`` builds it.

    :param name: one of :data:`PRESETS` (``"ddpg"``, ``"ddpg-paper"``, ``"td3"``, ``"sac"``, ``"sb3-ddpg"``,
        ``"tqc"``, ``"crossq"``, the ladder's ``"ladder-..."``)
    :param action_space: the env's action space, needed by the presets with action noise (the noise is sized to it)
    :param policy: the policy (``"MultiInputPolicy"`` for Dict observations)
    :param n_envs: number of envs the noise is for
    :param seed: the seed the model will be built with: the SB3 algorithms' (``td3``) action noise is seeded from it
        by the rule of :class:`sb3_ddpg_ext.common.seeding.Seeds` (:class:`sb3_ddpg_ext.DDPG` seeds its noise from the
        model's seed by the same rule)
    :return: ``(algorithm class, kwargs)``
    :raises ValueError: for an unknown name, or a preset with noise and no action space
    """
    config = preset_config(name, policy=policy)
    kwargs = dict(config.model_kwargs)
    if config.noise_type is not None:
        if action_space is None:
            raise ValueError(
                f"preset {name!r} uses {config.noise_type} action noise, sized to the action space: "
                "pass action_space=env.action_space"
            )
        noise_seed = None if seed is None else Seeds(seed).action_noise(config.algo_class)
        kwargs["action_noise"] = config.make_action_noise(action_space, n_envs=n_envs, seed=noise_seed)
    return config.algo_class, kwargs


def apply_preset(config: ZooConfig, name: str) -> ZooConfig:
    """
    Replace the algorithm settings of a YAML entry by a preset's, keeping the env's setup (:data:`ENV_SETUP_KEYS`:
    budget, env kwargs and wrappers, normalisation, policy, HER buffer).

    :param config: the entry
    :param name: the preset
    :return: the new config, for the preset's algorithm
    """
    preset = _lookup(name)
    entry = {key: value for key, value in config.hyperparams.items() if key in ENV_SETUP_KEYS}
    entry.update(preset.hyperparams)
    return parse_entry(
        entry, config.env_id, algo=preset.algo, file=f"{config.file} with preset '{name}'", entry=config.entry
    )
