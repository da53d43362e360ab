"""Named configurations (sb3_ddpg_ext.presets): each builds its algorithm with the settings it documents."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC, TD3

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.config import parse_entry
from sb3_ddpg_ext.noise import GaussianNoise, OUNoise
from sb3_ddpg_ext.presets import PRESETS, apply_preset, get_preset, list_presets, preset_config
from sb3_ddpg_ext.run.build import make_env, make_model


@pytest.fixture(scope="module")
def env():
    return gym.make("Pendulum-v1")


def test_names():
    assert {"ddpg", "ddpg-paper", "td3", "sac"} <= set(list_presets())
    for preset in PRESETS.values():
        assert preset.summary and preset.reference


@pytest.mark.parametrize("name", list_presets())
def test_every_preset_builds_and_steps(name, env):
    algo_class, kwargs = get_preset(name, env.action_space)
    model = algo_class(env=env, seed=0, **kwargs)
    model.learn(5)
    action, _ = model.predict(env.observation_space.sample(), deterministic=True)
    assert env.action_space.contains(action)


def test_ddpg_is_sb3_defaults(env):
    algo_class, kwargs = get_preset("ddpg", env.action_space)
    assert algo_class is DDPG
    preset, default = algo_class(env=env, **kwargs), DDPG("MlpPolicy", env)
    for attribute in (
        "learning_rate",
        "buffer_size",
        "learning_starts",
        "batch_size",
        "tau",
        "gamma",
        "gradient_steps",
    ):
        assert getattr(preset, attribute) == getattr(default, attribute), attribute
    assert preset.train_freq == default.train_freq
    assert preset.action_noise is None and default.action_noise is None
    assert preset.policy.net_arch == default.policy.net_arch == [400, 300]


def test_ddpg_paper_settings(env):
    algo_class, kwargs = get_preset("ddpg-paper", env.action_space)
    model = algo_class(env=env, seed=0, **kwargs)
    assert algo_class is DDPG
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    assert model.critic.optimizer.param_groups[0]["weight_decay"] == pytest.approx(1e-2)
    assert model.actor.optimizer.param_groups[0]["weight_decay"] == 0
    assert (model.gamma, model.tau, model.batch_size, model.buffer_size) == (0.99, 1e-3, 64, 1_000_000)
    assert model.policy.net_arch == [400, 300]
    assert model.policy.critic_action_layer == 1
    assert model.policy.output_layer_init == pytest.approx(3e-3)
    output = model.actor.mu[-2]
    assert float(output.weight.detach().abs().max()) <= 3e-3 and float(output.bias.detach().abs().max()) <= 3e-3
    noise = model.action_noise
    assert isinstance(noise, OUNoise)
    assert noise._theta == pytest.approx(0.15)
    np.testing.assert_allclose(noise.sigma, [0.2])


def test_td3_and_sac_are_sb3s(env):
    td3_class, td3_kwargs = get_preset("td3", env.action_space, seed=3)
    assert td3_class is TD3
    assert isinstance(td3_kwargs["action_noise"], GaussianNoise)
    np.testing.assert_allclose(td3_kwargs["action_noise"].sigma, [0.1])
    sac_class, sac_kwargs = get_preset("sac")  # no noise: no action space needed
    assert sac_class is SAC
    model = sac_class(env=env, **sac_kwargs)
    assert model.policy.net_arch == {"pi": [256, 256], "qf": [256, 256]} or model.policy.net_arch == [256, 256]


def test_errors():
    with pytest.raises(ValueError, match="unknown preset 'ddpg-2015'"):
        get_preset("ddpg-2015")
    with pytest.raises(ValueError, match=r"pass action_space=env\.action_space"):
        get_preset("ddpg-paper")


def test_presets_go_through_the_yaml_reader():
    config = preset_config("ddpg-paper")
    assert config.file == "preset 'ddpg-paper'"
    assert config.noise_type == "ornstein-uhlenbeck" and config.noise_std == 0.2


def test_apply_preset_keeps_the_env_setup():
    entry = {
        "n_timesteps": 123,
        "policy": "MlpPolicy",
        "normalize": True,
        "env_kwargs": {"g": 9.81},
        "learning_rate": 5e-4,
        "noise_type": "normal",
        "noise_std": 0.3,
    }
    config = apply_preset(parse_entry(entry, "Pendulum-v1", file="f.yml"), "td3")
    assert config.algo_class is TD3
    assert config.n_timesteps == 123 and config.env_kwargs == {"g": 9.81} and config.normalize is not None
    assert config.model_kwargs["learning_rate"] == 1e-3  # the preset's, not the entry's
    assert config.noise_std == 0.1
    model = make_model(config, make_env(config, seed=0), seed=0)
    assert isinstance(model, TD3)
    sac = apply_preset(config, "sac")
    assert sac.noise_type is None and sac.algo_class is SAC


def test_sb3_ddpg_is_stable_baselines3s_ddpg_with_its_defaults(env):
    import stable_baselines3

    algo_class, kwargs = get_preset("sb3-ddpg", env.action_space)
    assert algo_class is stable_baselines3.DDPG
    preset, default = algo_class(env=env, **kwargs), stable_baselines3.DDPG("MlpPolicy", env)
    for attribute in ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma"):
        assert getattr(preset, attribute) == getattr(default, attribute), attribute
    assert preset.action_noise is None and preset.policy.net_arch == default.policy.net_arch
    # the same settings as the 'ddpg' preset, on SB3's implementation
    assert dict(PRESETS["sb3-ddpg"].hyperparams) == dict(PRESETS["ddpg"].hyperparams)


LADDER = ["ladder-ddpg", "ladder-cdq", "ladder-delay", "ladder-smooth", "ladder-td3"]


def test_the_ladder_changes_one_thing_at_a_time(env):
    assert set(LADDER) <= set(list_presets())
    base = dict(PRESETS["ladder-ddpg"].hyperparams)
    changes = {
        "ladder-cdq": {"policy_kwargs"},
        "ladder-delay": {"policy_delay"},
        "ladder-smooth": {"target_policy_noise", "target_noise_clip"},
        "ladder-td3": {"policy_kwargs", "policy_delay", "target_policy_noise", "target_noise_clip"},
    }
    for name, keys in changes.items():
        hyperparams = dict(PRESETS[name].hyperparams)
        changed = {key for key in {*base, *hyperparams} if base.get(key) != hyperparams.get(key)}
        assert changed == keys, name
    # Our TD3 has the td3 preset's settings (SB3's TD3 has two critics by default)
    td3 = dict(PRESETS["td3"].hyperparams)
    ours = dict(PRESETS["ladder-td3"].hyperparams)
    assert ours.pop("policy_kwargs") == {**td3.pop("policy_kwargs"), "n_critics": 2}
    assert {k: v for k, v in ours.items() if k not in ("train_freq", "gradient_steps")} == td3
    expected = {
        "ladder-ddpg": (1, 1, 0.0),
        "ladder-cdq": (2, 1, 0.0),
        "ladder-delay": (1, 2, 0.0),
        "ladder-smooth": (1, 1, 0.2),
        "ladder-td3": (2, 2, 0.2),
    }
    for name, (n_critics, delay, noise) in expected.items():
        algo_class, kwargs = get_preset(name, env.action_space, seed=0)
        model = algo_class(env=env, seed=0, **kwargs)
        assert algo_class is DDPG and model.train_impl == "fast"
        assert (model.critic.n_critics, model.policy_delay, model.target_policy_noise) == (n_critics, delay, noise)
        assert model.batch_size == 256 and model.policy.net_arch == [400, 300]
        np.testing.assert_allclose(model.action_noise.sigma, [0.1])
    model.learn(104)  # the last, ladder-td3: our TD3 trains on the fast path
    assert model._n_updates == 4 and model._fast_update is not None and model.fast_path_fallback is None


def test_compare_accepts_the_ladder():
    from sb3_ddpg_ext.compare.methods import list_methods, resolve_method

    assert {*LADDER, "td3", "sac"} <= set(list_methods())
    config = resolve_method("ladder-td3", "Pendulum-v1")
    assert config.model_kwargs["policy_delay"] == 2 and config.model_kwargs["policy_kwargs"]["n_critics"] == 2
