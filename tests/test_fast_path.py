"""The fast training path (sb3_ddpg_ext.fast): the reference path's numbers to float tolerance, and fallbacks."""

import ast
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import SMALL
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv, FakeImageEnv
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecNormalize
from torch import nn

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.fast import FastMLPUpdate, UpdateSettings
from sb3_ddpg_ext.fast import flat as flat_module
from sb3_ddpg_ext.fast import update as update_module
from sb3_ddpg_ext.fast.sampler import DirectSampler, sample_batch

LOG_KEYS = ("train/critic_loss", "train/actor_loss", "train/q_mean", "train/n_updates", "train/q2_mean", "train/q_gap")
TD3_SETTINGS = dict(policy_delay=2, target_policy_noise=0.2, target_noise_clip=0.5)


def filled_model(impl: str, env="Pendulum-v1", policy="MlpPolicy", fill: int = 120, **kwargs) -> DDPG:
    """A model whose buffer holds ``fill`` transitions and that has not trained yet."""
    kwargs.setdefault("policy_kwargs", SMALL)
    kwargs.setdefault("batch_size", 32)
    model = DDPG(policy, env, learning_starts=10_000, seed=0, train_impl=impl, **kwargs)
    model.learn(fill)
    model._logger = configure(None, [""])
    return model


def run_updates(model: DDPG, calls: int = 6, batch_size: int = 32) -> list[list[float]]:
    """Train with varying gradient_steps from a fixed NumPy seed; return what each call logged."""
    np.random.seed(123)
    logs = []
    for i in range(calls):
        model.train(gradient_steps=1 + i % 3, batch_size=batch_size)
        logs.append([model.logger.name_to_value.get(key, math.nan) for key in LOG_KEYS])
    return logs


# The fast path computes the same update with other kernels (fused Adam, lerp_ soft updates, transposed products),
# so the last bits differ. Measured after the 12 updates of run_updates: parameters within 3e-7, logged values within
# 6e-7 relative. The tolerances leave a margin of 30x, far below what a wrong formula gives (1e-3 and more).
PARAM_TOL = dict(rtol=1e-5, atol=1e-5)
LOG_RTOL = 2e-5


def assert_same_model(a: DDPG, b: DDPG, atol: float = PARAM_TOL["atol"], moment_atol: float = 1e-6) -> None:
    """Same parameters and Adam moments to float tolerance (``atol``, ``moment_atol``), same step counts."""
    state_a, state_b = a.policy.state_dict(), b.policy.state_dict()
    assert state_a.keys() == state_b.keys()
    for name in state_a:
        th.testing.assert_close(state_a[name], state_b[name], rtol=PARAM_TOL["rtol"], atol=atol, msg=name)
    for opt_a, opt_b in ((a.actor.optimizer, b.actor.optimizer), (a.critic.optimizer, b.critic.optimizer)):
        opt_state_a, opt_state_b = opt_a.state_dict()["state"], opt_b.state_dict()["state"]
        assert opt_state_a.keys() == opt_state_b.keys()
        for key in opt_state_a:
            assert float(opt_state_a[key]["step"]) == float(opt_state_b[key]["step"])
            th.testing.assert_close(
                opt_state_a[key]["exp_avg"], opt_state_b[key]["exp_avg"], rtol=1e-4, atol=moment_atol
            )
            th.testing.assert_close(
                opt_state_a[key]["exp_avg_sq"], opt_state_b[key]["exp_avg_sq"], rtol=1e-4, atol=1e-9
            )


def assert_same_logs(a: list[list[float]], b: list[list[float]]) -> None:
    np.testing.assert_allclose(np.array(a, dtype=float), np.array(b, dtype=float), rtol=LOG_RTOL, atol=1e-7)


def pendulum_2_envs():
    return make_vec_env("Pendulum-v1", n_envs=2, seed=0)


EQUIVALENCE_CASES = {
    "default": dict(),
    "paper options": dict(
        actor_learning_rate=1e-4,
        critic_learning_rate=lambda p: 1e-3 * p,
        critic_weight_decay=1e-2,
        max_grad_norm=0.5,
        critic_loss="huber",
        policy_kwargs=dict(net_arch=[16, 16], critic_action_layer=1, output_layer_init=3e-3),
    ),
    "tanh, AdamW, shared extractor": dict(
        critic_weight_decay=0.1,
        policy_kwargs=dict(
            net_arch=dict(pi=[16], qf=[24, 8]),
            activation_fn=nn.Tanh,
            optimizer_class=th.optim.AdamW,
            share_features_extractor=True,
        ),
    ),
    "fused Adam": dict(policy_kwargs=dict(net_arch=[16, 16], optimizer_kwargs=dict(fused=True))),
    "foreach Adam": dict(policy_kwargs=dict(net_arch=[16, 16], optimizer_kwargs=dict(foreach=True))),
    "n-step returns": dict(n_steps=3),
    "optimize_memory_usage": dict(
        optimize_memory_usage=True, replay_buffer_kwargs=dict(handle_timeout_termination=False), buffer_size=100
    ),
    "full buffer, 2 envs": dict(env=pendulum_2_envs, buffer_size=40),
    "VecNormalize": dict(env=lambda: VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0))),
    "TD3": dict(policy_kwargs=dict(net_arch=[16, 16], n_critics=2), **TD3_SETTINGS),
    "TD3, 2 envs, n-step, VecNormalize": dict(
        env=lambda: VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=0)),
        n_steps=2,
        policy_kwargs=dict(net_arch=[16, 16], n_critics=2),
        **TD3_SETTINGS,
    ),
    "3 critics, delay 3, clipped noise, huber, clipping, paper options": dict(
        policy_delay=3,
        target_policy_noise=0.5,
        target_noise_clip=0.3,
        critic_loss="huber",
        max_grad_norm=0.5,
        critic_weight_decay=1e-2,
        policy_kwargs=dict(net_arch=[16, 8], n_critics=3, critic_action_layer=1, output_layer_init=3e-3),
    ),
    "TD3, tanh, AdamW, shared extractor": dict(
        policy_kwargs=dict(
            net_arch=dict(pi=[16], qf=[24, 8]),
            activation_fn=nn.Tanh,
            optimizer_class=th.optim.AdamW,
            share_features_extractor=True,
            n_critics=2,
        ),
        **TD3_SETTINGS,
    ),
    "HER, Dict of MultiBinary": dict(
        env=lambda: BitFlippingEnv(n_bits=4, continuous=True, max_steps=4),
        policy="MultiInputPolicy",
        replay_buffer_class=HerReplayBuffer,
        fill=60,
    ),
    "TD3, HER": dict(
        env=lambda: BitFlippingEnv(n_bits=4, continuous=True, max_steps=4),
        policy="MultiInputPolicy",
        replay_buffer_class=HerReplayBuffer,
        fill=60,
        policy_kwargs=dict(net_arch=[16, 16], n_critics=2),
        **TD3_SETTINGS,
    ),
}


@pytest.mark.parametrize("case", list(EQUIVALENCE_CASES))
def test_fast_and_reference_paths_give_the_same_numbers(case):
    kwargs = dict(EQUIVALENCE_CASES[case])
    env = kwargs.pop("env", "Pendulum-v1")
    models = {}
    for impl in ("reference", "fast"):
        model = filled_model(impl, env=env() if callable(env) else env, **kwargs)
        models[impl] = (model, run_updates(model))
    (reference, reference_logs), (fast, fast_logs) = models["reference"], models["fast"]
    assert fast._fast_update is not None and fast.fast_path_fallback is None
    assert reference._fast_update is None
    # Same losses, same parameters and optimizer states, to float tolerance
    assert_same_logs(fast_logs, reference_logs)
    assert_same_model(fast, reference)


@pytest.mark.parametrize("impl", ["reference", "fast"])
def test_td3_options_on_both_paths(impl):
    """Delayed updates leave actor and targets alone between actor steps; smoothing draws from torch's generator."""
    model = filled_model(impl, policy_kwargs=dict(net_arch=[16, 16], n_critics=2), **TD3_SETTINGS)
    assert len(model.critic(*[th.zeros(2, n) for n in (3, 1)])) == 2
    frozen = [
        p.detach().clone() for net in (model.actor, model.actor_target, model.critic_target) for p in net.parameters()
    ]
    critic = [p.detach().clone() for p in model.critic.parameters()]
    model.train(gradient_steps=1, batch_size=32)  # update 1: the critics only
    assert (model._fast_update is not None) == (impl == "fast")
    now = [p for net in (model.actor, model.actor_target, model.critic_target) for p in net.parameters()]
    assert all(th.equal(a, b) for a, b in zip(frozen, now))
    assert not any(th.equal(a, b) for a, b in zip(critic, model.critic.parameters()))
    assert "train/actor_loss" not in model.logger.name_to_value  # no actor step: not logged (SB3's TD3)
    values = model.logger.name_to_value
    assert values["train/q_mean"] == values["train/q1_mean"]
    assert values["train/q_gap"] == pytest.approx(values["train/q1_mean"] - values["train/q2_mean"])
    model.train(gradient_steps=1, batch_size=32)  # update 2: the actor and the targets too
    now = [p for net in (model.actor, model.actor_target, model.critic_target) for p in net.parameters()]
    assert not any(th.equal(a, b) for a, b in zip(frozen, now))
    assert np.isfinite(model.logger.name_to_value["train/actor_loss"])
    # Smoothing draws one (batch, action_dim) tensor of normals per update, as SB3's TD3; without it, none
    state = th.get_rng_state()
    model.train(gradient_steps=3, batch_size=32)
    after = th.get_rng_state()
    th.set_rng_state(state)
    for _ in range(3):
        th.zeros(32, 1).normal_(0, 0.2)
    assert th.equal(th.get_rng_state(), after)
    model.target_policy_noise = 0.0
    state = th.get_rng_state()
    model.train(gradient_steps=3, batch_size=32)
    assert th.equal(th.get_rng_state(), state)


def test_single_tensor_adam_formula_where_the_fused_kernel_is_missing(monkeypatch):
    """torch < 2.4 has no fused Adam on CPU: the flat buffers then take the single-tensor formula, same numbers."""
    monkeypatch.setattr(flat_module, "fused_adam_on_cpu", lambda: False)
    for kwargs in ({}, EQUIVALENCE_CASES["paper options"], EQUIVALENCE_CASES["tanh, AdamW, shared extractor"]):
        models = {impl: filled_model(impl, **kwargs) for impl in ("reference", "fast")}
        logs = {impl: run_updates(model) for impl, model in models.items()}
        assert_same_logs(logs["fast"], logs["reference"])
        assert_same_model(models["fast"], models["reference"])


def test_fused_adam_probe():
    assert flat_module.fused_adam_on_cpu() is (tuple(int(v) for v in th.__version__.split(".")[:2]) >= (2, 4))


def learned(impl: str) -> DDPG:
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=1)
    model = DDPG(
        "MlpPolicy",
        env,
        learning_starts=64,
        batch_size=32,
        train_freq=2,
        gradient_steps=3,
        action_noise=NormalActionNoise(np.zeros(1), 0.2 * np.ones(1)),
        policy_kwargs=SMALL,
        seed=1,
        train_impl=impl,
    )
    model.learn(600)
    return model


def test_whole_learn_is_the_same():
    """learn() end to end (fast action sampling, 2 envs, 402 updates): the same actions and final weights."""
    fast, reference = learned("fast"), learned("reference")
    assert fast._fast_update is not None and fast._n_updates == reference._n_updates == 402
    # Measured (initial weights drawn in SB3's order): actions within 1.6e-5, parameters within 6.0e-6, Adam's first
    # moments within 2.0e-6 where they are small (2.7e-5 on the largest); the rounding grows over the 402 updates,
    # hence wider tolerances than PARAM_TOL's
    np.testing.assert_allclose(fast.replay_buffer.actions, reference.replay_buffer.actions, atol=1e-3)
    assert_same_model(fast, reference, atol=1e-4, moment_atol=2e-5)


def test_fast_path_is_the_default():
    model = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=20, batch_size=16, policy_kwargs=SMALL, seed=0)
    assert model.train_impl == "fast"
    model.learn(40)
    assert isinstance(model._fast_update, FastMLPUpdate) and model.fast_path_fallback is None
    # The networks' parameters now live in the fast path's flat buffers, still as the modules' parameters
    critic_flat = model._fast_update.critic.flat
    assert all(
        p.untyped_storage().data_ptr() == critic_flat.untyped_storage().data_ptr() for p in model.critic.parameters()
    )


def test_bad_train_impl():
    with pytest.raises(ValueError, match="train_impl"):
        DDPG("MlpPolicy", "Pendulum-v1", train_impl="compiled")


def test_gradients_and_clipping_as_reference():
    """After train(), p.grad holds the last step's (clipped) gradients, as with the reference path."""
    grads = {}
    for impl in ("reference", "fast"):
        model = filled_model(impl, max_grad_norm=1e-3)
        np.random.seed(0)
        model.train(gradient_steps=1, batch_size=32)
        grads[impl] = [p.grad.clone() for p in (*model.critic.parameters(), *model.actor.parameters())]
        critic_norm = th.nn.utils.get_total_norm([p.grad for p in model.critic.parameters()])
        assert critic_norm <= 1e-3 * (1 + 1e-4)
        assert all(p.requires_grad for p in model.critic.parameters())
    for a, b in zip(grads["fast"], grads["reference"]):
        th.testing.assert_close(a, b, rtol=1e-4, atol=1e-7)


def test_training_mode_flags():
    model = filled_model("fast")
    model.train(gradient_steps=1, batch_size=32)
    assert model.policy.training
    assert all(m.training for m in (*model.actor.modules(), *model.critic.modules()))
    assert not any(m.training for m in (*model.actor_target.modules(), *model.critic_target.modules()))
    model.learning_starts = 0
    model._sample_action(0, None, 1)
    assert not model.policy.training and not any(m.training for m in model.actor.modules())


def test_training_mode_reaches_modules_that_override_train():
    """The cheap flag setting still calls a module's own train() (a custom layer keeping extra state)."""
    calls = []

    class Recording(nn.Identity):
        def train(self, mode=True):
            calls.append(mode)
            return super().train(mode)

    model = filled_model("reference")
    model.actor.mu.append(Recording())
    model.policy.set_training_mode(False)
    model.policy.set_training_mode(True)
    assert calls == [False, True]
    assert all(m.training for m in model.actor.modules()) and model.policy.training


def test_small_nets_train_on_one_thread(monkeypatch):
    """Below SINGLE_THREAD_MFLOP the update runs on one thread, and the caller's thread count comes back."""
    seen = []
    real_steps = FastMLPUpdate._train_steps

    def recording_steps(self, *args):
        seen.append(th.get_num_threads())
        return real_steps(self, *args)

    monkeypatch.setattr(FastMLPUpdate, "_train_steps", recording_steps)
    before = th.get_num_threads()
    try:
        th.set_num_threads(2)
        model = filled_model("fast")  # [16, 16], batch 32: far below the threshold
        model.train(gradient_steps=1, batch_size=32)
        assert th.get_num_threads() == 2
        monkeypatch.setattr(update_module, "SINGLE_THREAD_MFLOP", 0.0)  # every net counts as large
        model.train(gradient_steps=1, batch_size=32)
        assert seen == [1, 2] and th.get_num_threads() == 2
    finally:
        th.set_num_threads(before)


def test_sample_action_is_sb3s():
    model = filled_model("fast", action_noise=NormalActionNoise(np.zeros(1), 0.3 * np.ones(1)))
    model.train(gradient_steps=2, batch_size=32)
    model._last_obs = np.random.randn(1, 3).astype(np.float32)
    np.random.seed(5)
    fast = model._fast_update.sample_action(model.policy, model._last_obs, model.action_noise, 1)
    np.random.seed(5)
    sb3 = OffPolicyAlgorithm._sample_action(model, 0, model.action_noise, 1)
    assert fast is not None
    for a, b in zip(fast, sb3):  # bit for bit: the fast path keeps SB3's unscale/scale round trip
        np.testing.assert_array_equal(a, b)
    # DDPG._sample_action takes it once learning has started...
    np.random.seed(5)
    for a, b in zip(model._sample_action(0, model.action_noise, 1), fast):
        np.testing.assert_array_equal(a, b)
    # ...but not during the warm-up (SB3's uniform actions), nor for a policy it was not built for
    model._fast_update.sample_action = lambda *args: pytest.fail("the actor acted during the warm-up")
    action, _ = model._sample_action(10**9, None, 1)
    assert model.action_space.contains(action[0])
    del model._fast_update.sample_action
    other = DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=SMALL, seed=0)
    assert model._fast_update.sample_action(other.policy, model._last_obs, None, 1) is None


def test_sample_action_with_asymmetric_bounds_and_two_envs():
    """SB3's unscale/scale round trip, kept, gives SB3's actions for any Box bounds, with several envs."""
    env = make_vec_env(
        "Pendulum-v1", n_envs=2, seed=0, wrapper_class=gym.wrappers.RescaleAction,
        wrapper_kwargs=dict(min_action=0.5, max_action=3.0),
    )  # fmt: skip
    model = filled_model("fast", env=env)
    model.train(gradient_steps=1, batch_size=32)
    model._last_obs = np.random.randn(2, 3).astype(np.float32)
    fast = model._fast_update.sample_action(model.policy, model._last_obs, None, 2)
    sb3 = OffPolicyAlgorithm._sample_action(model, 0, None, 2)
    assert fast is not None and fast[0].shape == (2, 1)
    for a, b in zip(fast, sb3):
        np.testing.assert_array_equal(a, b)
    assert np.all((fast[0] >= 0.5) & (fast[0] <= 3.0))


def test_unscale_is_sb3s_bit_for_bit():
    """The precomputed unscale terms give SB3's unscale_action exactly, and follow a replaced action space."""
    env = make_vec_env(
        "Pendulum-v1", n_envs=2, seed=0, wrapper_class=gym.wrappers.RescaleAction,
        wrapper_kwargs=dict(min_action=-0.3, max_action=2.7),
    )  # fmt: skip
    model = filled_model("fast", env=env)
    model.train(gradient_steps=1, batch_size=32)
    update = model._fast_update
    scaled = np.random.default_rng(0).uniform(-1, 1, size=(1000, 1)).astype(np.float32)
    scaled[:3, 0] = (-1.0, 0.0, 1.0)
    ours, sb3 = update._unscale(scaled), model.policy.unscale_action(scaled)
    assert ours.dtype == sb3.dtype == np.float32
    np.testing.assert_array_equal(ours, sb3)
    model.policy.action_space = gym.spaces.Box(-5.0, 1.0, (1,), np.float32)
    np.testing.assert_array_equal(update._unscale(scaled), model.policy.unscale_action(scaled))


def test_save_load_and_switching_paths(tmp_path):
    model = filled_model("fast")
    run_updates(model, calls=3)
    model.save(tmp_path / "fast")
    loaded = {impl: DDPG.load(tmp_path / "fast", env=model.env, train_impl=impl) for impl in ("fast", "reference")}
    for other in loaded.values():
        other.replay_buffer = model.replay_buffer
        other._logger = configure(None, [""])
        assert_same_model(other, model)
        assert other._fast_update is None  # rebuilt on first use, never saved
    logs = {impl: run_updates(other, calls=3) for impl, other in loaded.items()}
    assert_same_logs(logs["fast"], logs["reference"])
    assert_same_model(loaded["fast"], loaded["reference"])
    # Switching path in the middle of training changes nothing either
    loaded["fast"].train_impl = "reference"
    loaded["reference"].train_impl = "fast"
    assert_same_logs(run_updates(loaded["fast"], calls=2), run_updates(loaded["reference"], calls=2))
    assert_same_model(loaded["fast"], loaded["reference"])


def test_fast_path_rebuilds_after_state_changes():
    model = filled_model("fast")
    run_updates(model, calls=2)
    first = model._fast_update
    model.critic.optimizer.zero_grad()  # grads set to None: the flat views are gone
    model.train(gradient_steps=1, batch_size=32)
    assert model._fast_update is not first and model._fast_update.in_sync(model.policy)
    state = model.critic.optimizer.state_dict()
    model.critic.optimizer.load_state_dict(state)  # new state tensors
    assert not model._fast_update.in_sync(model.policy)
    model.train(gradient_steps=1, batch_size=32)
    assert model._fast_update.in_sync(model.policy)
    # One entry's moments, or one whole entry, replaced by hand
    param = model.actor.optimizer.param_groups[0]["params"][1]
    entry = model.actor.optimizer.state[param]
    entry["exp_avg"] = entry["exp_avg"].clone()
    assert not model._fast_update.in_sync(model.policy)
    model.train(gradient_steps=1, batch_size=32)
    assert model._fast_update.in_sync(model.policy)
    model.actor.optimizer.state[param] = {
        key: value.clone() for key, value in model.actor.optimizer.state[param].items()
    }
    assert not model._fast_update.in_sync(model.policy)
    del model.actor.optimizer.state[param]["exp_avg"]
    assert not model._fast_update.in_sync(model.policy)  # no KeyError either


FALLBACK_CASES = {
    "layer norm": (dict(policy_kwargs=dict(net_arch=[16], layer_norm=True)), "actor that is not"),
    "SGD": (dict(policy_kwargs=dict(net_arch=[16], optimizer_class=th.optim.SGD)), "optimizer SGD"),
    "amsgrad": (dict(policy_kwargs=dict(net_arch=[16], optimizer_kwargs=dict(amsgrad=True))), "amsgrad"),
    "maximize Adam": (dict(policy_kwargs=dict(net_arch=[16], optimizer_kwargs=dict(maximize=True))), "maximize"),
    "ELU": (dict(policy_kwargs=dict(net_arch=[16], activation_fn=nn.ELU)), "actor that is not"),
    "CNN": (
        dict(
            env=FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=False),
            policy="CnnPolicy",
            buffer_size=100,
            fill=20,
            policy_kwargs=dict(net_arch=[8], features_extractor_kwargs=dict(features_dim=8)),
        ),
        "NatureCNN",
    ),
}


@pytest.mark.parametrize("case", list(FALLBACK_CASES))
def test_fallback_to_reference(case):
    kwargs, reason = FALLBACK_CASES[case]
    model = filled_model("fast", **kwargs)
    model.train(gradient_steps=2, batch_size=8)
    assert model._fast_update is None
    assert reason in model.fast_path_fallback
    assert model._n_updates == 2 and np.isfinite(model.logger.name_to_value["train/critic_loss"])


def test_wrapped_optimizer_step_falls_back():
    """A patched or hooked optimizer step must run: the fast path, which does not call it, steps aside."""
    model = filled_model("fast")
    model.train(gradient_steps=1, batch_size=32)
    assert model._fast_update is not None
    calls = []
    step = model.critic.optimizer.step
    model.critic.optimizer.step = lambda *args, **kwargs: (calls.append(1), step(*args, **kwargs))[1]
    model.train(gradient_steps=2, batch_size=32)
    assert len(calls) == 2 and model._fast_update is None and "wrapped" in model.fast_path_fallback
    del model.critic.optimizer.step
    handle = model.actor.optimizer.register_step_post_hook(lambda *args: calls.append(2))
    model.train(gradient_steps=1, batch_size=32)
    assert calls[-1] == 2 and model._fast_update is None
    handle.remove()
    model.train(gradient_steps=1, batch_size=32)
    assert model._fast_update is not None


@pytest.mark.slow
@pytest.mark.long
def test_learning_curves_agree_over_seeds():
    """Five seeds of Pendulum-v1, fast and reference path: the final returns agree within their confidence interval."""
    final = {}
    for impl in ("fast", "reference"):
        for seed in range(5):
            model = DDPG(
                "MlpPolicy", "Pendulum-v1", learning_starts=200, policy_kwargs=dict(net_arch=[64, 64]), seed=seed,
                action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)), train_impl=impl,
            )  # fmt: skip
            model.learn(4000)
            returns = [info["r"] for info in model.ep_info_buffer]
            assert len(returns) == 20
            final[impl, seed] = returns
    last = {impl: np.array([np.mean(final[impl, s][-5:]) for s in range(5)]) for impl in ("fast", "reference")}
    first = np.array([np.mean(final["fast", s][:3]) for s in range(5)])
    # Welch's 95% interval of the difference of the mean final returns, over 5 seeds each, must contain 0
    diff = last["fast"].mean() - last["reference"].mean()
    half_width = 2.31 * math.sqrt(last["fast"].var(ddof=1) / 5 + last["reference"].var(ddof=1) / 5)
    assert abs(diff) <= half_width + 1.0, (last, diff, half_width)
    # and both learn: the last episodes are much better than the first ones
    assert last["fast"].mean() > first.mean() + 300 and last["reference"].mean() > first.mean() + 300


def test_gym_env_with_float64_observations():
    """SB3 casts float64 observations to float32 in preprocessing; the direct sampler does the same."""

    class Float64Obs(gym.ObservationWrapper):
        def __init__(self, env):
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)

        def observation(self, obs):
            return obs.astype(np.float64)

    logs, models = {}, {}
    for impl in ("reference", "fast"):
        models[impl] = model = filled_model(impl, env=Float64Obs(gym.make("Pendulum-v1")))
        logs[impl] = run_updates(model, calls=3)
        assert model.replay_buffer.observations.dtype == np.float64
    assert models["fast"]._fast_update.sampler is not None  # the direct sampler's cast, not the buffer's sample()
    assert_same_logs(logs["fast"], logs["reference"])
    assert_same_model(models["fast"], models["reference"])


@pytest.mark.parametrize("optimize_memory_usage, n_envs", [(False, 1), (False, 3), (True, 1), (True, 2)])
def test_direct_sampler_is_replay_buffer_sample(optimize_memory_usage, n_envs):
    """Same indices, same values as ReplayBuffer.sample, terminal and truncated transitions included, full or not."""
    obs_space, act_space = gym.spaces.Box(-5, 5, (3,), np.float32), gym.spaces.Box(-1, 1, (2,), np.float32)
    buffer = ReplayBuffer(
        20, obs_space, act_space, n_envs=n_envs, optimize_memory_usage=optimize_memory_usage,
        handle_timeout_termination=not optimize_memory_usage,
    )  # fmt: skip
    rng = np.random.default_rng(0)
    gamma = 0.9
    step = 0
    for added in (13, 14):  # part-filled, then wrapped around
        for _ in range(added):
            obs, next_obs = rng.normal(size=(2, n_envs, 3)).astype(np.float32)
            # every third step ends an episode: a termination at odd steps, a time-limit truncation at even ones
            done = np.array([(step + env) % 3 == 0 for env in range(n_envs)])
            infos = [{"TimeLimit.truncated": (step + env) % 2 == 0} for env in range(n_envs)]
            buffer.add(obs, next_obs, rng.uniform(-1, 1, (n_envs, 2)), rng.normal(size=n_envs), done, infos)
            step += 1
        assert buffer.dones.any() and (optimize_memory_usage or buffer.timeouts.any())
        sampler = DirectSampler(buffer, 64, gamma)
        for seed in range(3):
            np.random.seed(seed)
            ours = sampler.sample()
            np.random.seed(seed)
            data = buffer.sample(64)
            th.testing.assert_close(ours.features, data.observations, rtol=0, atol=0)
            th.testing.assert_close(ours.next_features, data.next_observations, rtol=0, atol=0)
            th.testing.assert_close(ours.actions, data.actions, rtol=0, atol=0)
            th.testing.assert_close(ours.rewards, data.rewards, rtol=0, atol=0)
            th.testing.assert_close(ours.bootstrap, (1 - data.dones) * gamma, rtol=0, atol=0)
            assert 0 < int((ours.bootstrap == 0).sum()) < 64  # some transitions end an episode, some do not
    assert buffer.full
    # sample_batch keeps the sampler while it reads the same buffer at the same settings, and drops it otherwise
    assert sample_batch(buffer, 64, gamma, None, None, sampler)[1] is sampler
    assert sample_batch(buffer, 64, 0.5, None, None, sampler)[1] is not sampler


def test_the_update_reads_its_settings_not_the_model():
    """FastMLPUpdate trains from a policy, a buffer and explicit settings: values differing from the model's count."""
    settings = dict(gamma=0.9, tau=0.1, max_grad_norm=0.5, critic_loss="huber")
    expected = filled_model("fast", **settings)
    np.random.seed(0)
    expected.train(gradient_steps=3, batch_size=32)
    model = filled_model("fast")  # SB3's defaults: gamma 0.99, tau 0.005, no clipping, MSE
    update = FastMLPUpdate(model.policy)
    explicit = UpdateSettings(gamma=0.9, tau=0.1, max_grad_norm=0.5, huber=True)
    np.random.seed(0)
    critic_loss, _, _ = update.train(model.replay_buffer, 3, 32, explicit)
    assert critic_loss == pytest.approx(expected.logger.name_to_value["train/critic_loss"], rel=LOG_RTOL)
    assert_same_model(model, expected)
    with pytest.raises(AttributeError):
        explicit.gamma = 0.5  # frozen


def test_fast_package_does_not_import_the_algorithm():
    """sb3_ddpg_ext.fast depends on the policy and explicit values, never on sb3_ddpg_ext.ddpg."""
    package = Path(__file__).resolve().parents[1] / "sb3_ddpg_ext" / "fast"
    for path in package.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [alias.name for alias in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""] + [f"{node.module}.{alias.name}" for alias in node.names]
            assert not any(name.startswith("sb3_ddpg_ext.ddpg") for name in names), (path.name, names)


def test_verbose_fallback_reason_is_printed_once(capsys):
    model = filled_model("fast", policy_kwargs=dict(net_arch=[16], layer_norm=True), verbose=1)
    capsys.readouterr()
    for _ in range(3):
        model.train(gradient_steps=1, batch_size=8)
    out = capsys.readouterr().out
    assert out.count("DDPG trains with the reference update") == 1 and model.fast_path_fallback in out
