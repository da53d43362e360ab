"""TD3's settings on our DDPG are SB3's TD3: the same weights after training from the same seed."""

import random

import numpy as np
import pytest
import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.noise import NormalActionNoise

from sb3_ddpg_ext import DDPG

TD3_SETTINGS = dict(policy_delay=2, target_policy_noise=0.2, target_noise_clip=0.5)
SMALL_TD3 = dict(policy_kwargs=dict(net_arch=[32, 32], n_critics=2), **TD3_SETTINGS)
SMALL_SB3 = dict(policy_kwargs=dict(net_arch=[32, 32]))


def _models(steps: int, ours_kwargs: dict, theirs_kwargs: dict | None = None) -> tuple[DDPG, TD3]:
    """
    Our DDPG and SB3's TD3 from the same seed, trained ``steps`` env steps.

    Both draw the same random numbers, in the same order, to build their networks: the same seed gives the same
    initial weights (asserted), and the generators are then in the same state.
    """
    # SB3 TD3's defaults throughout (lr 1e-3, batch 256, tau 0.005, gamma 0.99, [400, 300], learning starts at 100),
    # the TD3 paper's exploration noise
    common = dict(action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)), learning_starts=100, seed=3)
    theirs = TD3("MlpPolicy", "Pendulum-v1", **common, **(theirs_kwargs or {}))
    # The global generators (torch's for the smoothing noise, NumPy's for the batches and the exploration noise)
    # as TD3 left them, to give TD3 back before it trains
    generators = th.get_rng_state(), np.random.get_state(), random.getstate()
    ours = DDPG("MlpPolicy", "Pendulum-v1", **common, **ours_kwargs)
    assert th.equal(th.get_rng_state(), generators[0])  # the same number of draws to build the networks
    ours_params, theirs_params = list(ours.policy.parameters()), list(theirs.policy.parameters())
    assert [p.shape for p in ours_params] == [p.shape for p in theirs_params]
    assert all(th.equal(a, b) for a, b in zip(ours_params, theirs_params))  # no copy needed
    ours.learn(steps)
    th.set_rng_state(generators[0])
    np.random.set_state(generators[1])
    random.setstate(generators[2])
    theirs.learn(steps)
    return ours, theirs


def _max_difference(ours: DDPG, theirs: TD3) -> float:
    return max(
        float((a - b).abs().max().detach()) for a, b in zip(ours.policy.parameters(), theirs.policy.parameters())
    )


@pytest.mark.slow
def test_reference_path_equals_sb3_td3():
    ours, theirs = _models(300, dict(train_impl="reference", policy_kwargs=dict(n_critics=2), **TD3_SETTINGS))
    assert ours._n_updates == theirs._n_updates == 200
    # After 200 updates (100 actor steps) with the same smoothing and exploration draws: the same weights, targets
    # included, and the same actions taken
    for a, b in zip(ours.policy.parameters(), theirs.policy.parameters()):
        th.testing.assert_close(a, b, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(ours.replay_buffer.actions, theirs.replay_buffer.actions)
    for key in ("train/critic_loss", "train/actor_loss"):
        assert ours.logger.name_to_value[key] == pytest.approx(theirs.logger.name_to_value[key], rel=1e-5)


@pytest.mark.parametrize("impl, tolerance", [("reference", 1e-6), ("fast", 1e-5)])
def test_small_nets_equal_sb3_td3_on_both_paths(impl, tolerance):
    ours, theirs = _models(160, dict(train_impl=impl, **SMALL_TD3), SMALL_SB3)
    assert (ours._fast_update is not None) == (impl == "fast")
    assert _max_difference(ours, theirs) < tolerance


def test_delay_and_smoothing_with_one_critic_is_sb3_td3_with_one_critic():
    kwargs = dict(train_impl="reference", policy_kwargs=dict(net_arch=[32, 32]), **TD3_SETTINGS)
    ours, theirs = _models(160, kwargs, dict(policy_kwargs=dict(net_arch=[32, 32], n_critics=1)))
    assert _max_difference(ours, theirs) < 1e-6


@pytest.mark.parametrize("missing", [dict(policy_delay=1), dict(target_policy_noise=0.0), dict(target_noise_clip=0.1)])
def test_one_option_changed_is_not_td3(missing):
    """The comparisons above can fail: with one option changed the weights differ after a few updates."""
    ours, theirs = _models(200, dict(train_impl="reference", **{**SMALL_TD3, **missing}), SMALL_SB3)
    assert _max_difference(ours, theirs) > 1e-4  # 100 times the tolerance of the tests above
