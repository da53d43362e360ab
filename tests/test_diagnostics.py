"""Diagnostics (sb3_ddpg_ext.diagnostics): the overestimation estimate on known answers, Q statistics in TensorBoard."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.diagnostics import (
    OverestimationCallback,
    QStatsCallback,
    default_tail,
    discounted_returns,
    evaluate_with_q,
    overestimation_bias,
)


def tiny():
    """Small settings (a new dict each time: SB3 adds keys to policy_kwargs)."""
    return {"policy_kwargs": {"net_arch": [8, 8]}, "learning_starts": 20, "batch_size": 16, "buffer_size": 1000}


def test_discounted_returns_restart_at_episode_ends():
    returns = discounted_returns([1, 1, 1, 2, 2], 0.5, [False, False, True, False, True])
    np.testing.assert_allclose(returns, [1.75, 1.5, 1.0, 3.0, 2.0])


def test_overestimation_bias_known_answer():
    # A critic that says 2 everywhere, along one terminated episode of rewards 1, 1, 1 with gamma 0.5:
    # G = 1.75, 1.5, 1 -> bias = mean(0.25, 0.5, 1) = 7/12, normalised by |mean G| = 17/12
    estimate = overestimation_bias([2, 2, 2], [1, 1, 1], 0.5, [False, False, True])
    assert estimate.bias == pytest.approx(7 / 12)
    assert estimate.mean_return == pytest.approx(17 / 12)
    assert estimate.normalised_bias == pytest.approx(7 / 17)
    assert estimate.mean_q == 2 and estimate.n_states == 3


def test_truncated_episodes_leave_out_their_tail():
    # Two episodes of 4 steps; the second is truncated: its last 2 states are left out (tail 2, at most half)
    q = [0, 0, 0, 0, 10, 10, 99, 99]
    rewards = [1] * 8
    ends = [False, False, False, True] * 2
    truncated = [False] * 7 + [True]
    estimate = overestimation_bias(q, rewards, 1.0, ends, truncated, tail=5)
    g = [4, 3, 2, 1, 4, 3]
    assert estimate.n_states == 6
    assert estimate.bias == pytest.approx(np.mean(np.array([0, 0, 0, 0, 10, 10]) - g))
    assert default_tail(0.99) == 230 and default_tail(0.0) == 0


class ConstantRewardEnv(gym.Env):
    """Reward 1 at every step, terminated after 5 steps."""

    observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.full(2, self.t / 10, np.float32), 1.0, self.t == 5, False, {}


@pytest.mark.parametrize("algo", [DDPG, TD3, SAC])
def test_evaluation_with_a_fixed_critic_gives_the_hand_computed_bias(algo, monkeypatch):
    env = make_vec_env(ConstantRewardEnv, n_envs=1, seed=0)
    model = algo("MlpPolicy", env, gamma=0.9, seed=0, **tiny())
    monkeypatch.setattr(model.critic, "q1_forward", lambda obs, actions: th.full((obs.shape[0], 1), 3.0))
    result = evaluate_with_q(model, env, n_episodes=2)
    g = [sum(0.9**k for k in range(5 - t)) for t in range(5)]  # 4.0951, 3.439, 2.71, 1.9, 1
    assert result["mean_return"] == 5.0 and result["returns"] == [5.0, 5.0]
    assert result["n_bias_states"] == 10
    assert result["mean_discounted_return"] == pytest.approx(np.mean(g))
    assert result["bias"] == pytest.approx(3.0 - np.mean(g))
    assert result["normalised_bias"] == pytest.approx((3.0 - np.mean(g)) / np.mean(g))


def test_an_evaluation_enters_eval_mode_once_and_gives_each_module_its_mode_back(monkeypatch):
    """Eval mode (a walk over every module) is entered for the evaluation, not at each of its steps (per step it was
    most of an evaluation's time); every prediction and Q-value is read in it; the modes are given back after."""
    from sb3_contrib import CrossQ

    import sb3_ddpg_ext.diagnostics.callbacks as callbacks

    model = CrossQ("MlpPolicy", make_vec_env(ConstantRewardEnv, n_envs=1, seed=0), seed=0, **tiny())
    model.policy.set_training_mode(True)
    entered, modes_seen = [], []
    real_eval_mode, real_predict = callbacks.eval_mode, model.predict

    def counting(module):
        entered.append(type(module).__name__)
        return real_eval_mode(module)

    def predict(*args, **kwargs):
        modes_seen.append(any(m.training for m in model.policy.modules()))
        return real_predict(*args, **kwargs)

    monkeypatch.setattr(callbacks, "eval_mode", counting)
    monkeypatch.setattr(model, "predict", predict)
    result = evaluate_with_q(model, make_vec_env(ConstantRewardEnv, n_envs=1, seed=1), n_episodes=3)
    assert sum(result["lengths"]) == 15 and len(modes_seen) == 15 and not any(modes_seen)
    assert len(entered) == 2  # the policy and its critic, once each for the 15 steps
    assert model.policy.training and all(m.training for m in model.critic.modules())


def test_q_histograms_and_twin_critic_gap_reach_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = TD3("MlpPolicy", "Pendulum-v1", seed=0, **tiny())
    model.set_logger(configure(str(tmp_path), ["tensorboard", "csv"]))
    stats = QStatsCallback(log_freq=50)
    evaluation = OverestimationCallback(make_vec_env("Pendulum-v1", n_envs=1, seed=1), eval_freq=200, n_eval_episodes=1)
    model.learn(400, callback=[stats, evaluation], log_interval=1)
    assert {"q_mean", "q_min", "q_max", "critic_gap_mean", "critic_gap_abs_mean"} <= set(stats.last)
    assert stats.last["q_min"] <= stats.last["q_mean"] <= stats.last["q_max"]
    assert [e["step"] for e in evaluation.evaluations] == [200, 400]
    events = EventAccumulator(str(tmp_path), size_guidance={"histograms": 0, "scalars": 0})
    events.Reload()
    assert "diagnostics/q_histogram" in events.Tags()["histograms"]
    assert {"diagnostics/critic_gap_mean", "diagnostics/overestimation_bias"} <= set(events.Tags()["scalars"])
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    assert "diagnostics/q_histogram" not in header and "diagnostics/q_mean" in header


def test_train_diagnostics_flag(tmp_path, capsys):
    file = tmp_path / "tiny.yml"
    file.write_text(
        "Pendulum-v1:\n  n_timesteps: 400\n  policy: 'MlpPolicy'\n  learning_starts: 50\n  batch_size: 16\n"
        "  policy_kwargs: 'dict(net_arch=[8, 8])'\n"
    )
    argv = ["train", "--env", "Pendulum-v1", "--hyperparams", str(file), "--eval-freq", "200", "--n-eval-episodes", "1"]
    assert main([*argv, "--diagnostics", "--log-folder", str(tmp_path / "logs"), "--no-progress-bar"]) == 0
    (progress,) = (tmp_path / "logs").glob("*/*/progress.csv")
    header = progress.read_text().splitlines()[0].split(",")
    assert {"diagnostics/q_mean", "diagnostics/overestimation_bias"} <= set(header)


@pytest.mark.parametrize("algo", [DDPG, SAC])
def test_q_stats_of_one_critic_and_of_sac(algo):
    model = algo("MlpPolicy", "Pendulum-v1", seed=0, **tiny())
    stats = QStatsCallback(log_freq=10**9)
    model.learn(60, callback=stats)
    recorded = stats.record()
    assert recorded["q_min"] <= recorded["q_mean"] <= recorded["q_max"]
    assert ("critic_gap_mean" in recorded) == (algo is SAC)  # DDPG has one critic, SAC two


@pytest.mark.parametrize("algo", ["ddpg-twin", TD3])
def test_twin_critics_each_logged_with_their_gap(algo, tmp_path):
    """Our DDPG with n_critics=2 and SB3's TD3 alike: each critic's Q and bias, their gap, the bias of their min."""
    kwargs = tiny()
    if algo == "ddpg-twin":
        kwargs["policy_kwargs"]["n_critics"] = 2
        model = DDPG("MlpPolicy", "Pendulum-v1", seed=0, policy_delay=2, target_policy_noise=0.2, **kwargs)
    else:
        model = TD3("MlpPolicy", "Pendulum-v1", seed=0, **kwargs)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    stats = QStatsCallback(log_freq=10**9)
    eval_env = make_vec_env("Pendulum-v1", n_envs=1, seed=1)
    evaluation = OverestimationCallback(eval_env, eval_freq=200, n_eval_episodes=1)
    model.learn(400, callback=[stats, evaluation], log_interval=1)
    recorded = stats.record()
    assert {"q1_mean", "q2_mean", "critic_gap_mean", "q_min_critics_mean"} <= set(recorded)
    assert recorded["q1_mean"] == pytest.approx(recorded["q_mean"])
    assert recorded["critic_gap_mean"] == pytest.approx(recorded["q1_mean"] - recorded["q2_mean"], abs=1e-5)
    assert recorded["q_min_critics_mean"] <= min(recorded["q1_mean"], recorded["q2_mean"]) + 1e-6
    result = evaluation.evaluations[-1]
    assert len(result["critic_biases"]) == 2 and result["critic_biases"][0] == pytest.approx(result["bias"])
    assert result["min_critics_bias"] <= min(result["critic_biases"]) + 1e-6
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    expected = {
        "diagnostics/overestimation_bias_q2",
        "diagnostics/overestimation_bias_min_critics",
        "diagnostics/eval_q_gap",
    }
    assert expected <= set(header)
    if algo == "ddpg-twin":  # and the update logs both critics (train/q_mean is the first's, as with one critic)
        assert {"train/q_mean", "train/q1_mean", "train/q2_mean", "train/q_gap"} <= set(header)
