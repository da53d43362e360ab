"""Learning tests: fixed seeds, budgets that fit CI, thresholds with margin.

Measured when these were written (2 shared CPU cores): Pendulum-v1, 8000 steps, seeds 0 and 1 gave -173 and -168
(threshold -400); FetchReach-v4 with HER, 10000 steps, seeds 0, 1 and 2 gave success rates of 1.0, 0.95 and 1.0
over 20 episodes, where a random policy gets 0.0 (threshold: random + 0.5). At 4000 steps the same settings gave
0.0 to 0.35 depending on the seed: too close to call, hence the longer budget (40-70 s here).
"""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise

from sb3_ddpg_ext import DDPG


def pendulum_model(seed: int) -> DDPG:
    return DDPG(
        "MlpPolicy",
        "Pendulum-v1",
        gamma=0.98,
        learning_starts=1000,
        action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)),
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=seed,
    )


@pytest.mark.slow
def test_pendulum_learns():
    model = pendulum_model(seed=0)
    model.learn(8000)
    eval_env = Monitor(gym.make("Pendulum-v1"))
    eval_env.reset(seed=123)
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    assert mean_return > -400, f"mean evaluation return {mean_return:.1f} <= -400"


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_pendulum_learns_more_seeds(seed):
    model = pendulum_model(seed=seed)
    model.learn(10_000)
    eval_env = Monitor(gym.make("Pendulum-v1"))
    eval_env.reset(seed=123)
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    assert mean_return > -400


def success_rate(policy, env: gym.Env, n_episodes: int = 20) -> float:
    successes = []
    for episode in range(n_episodes):
        obs, _ = env.reset(seed=1000 + episode)
        done, info = False, {}
        while not done:
            action = policy(obs)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        successes.append(float(info["is_success"]))
    return float(np.mean(successes))


@pytest.mark.slow
def test_fetch_reach_her_learns():
    gymnasium_robotics = pytest.importorskip("gymnasium_robotics", reason="needs the robotics extra")
    gym.register_envs(gymnasium_robotics)
    env = gym.make("FetchReach-v4")
    model = DDPG(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        buffer_size=50_000,
        learning_starts=1000,
        gamma=0.95,
        tau=0.05,
        action_noise=NormalActionNoise(np.zeros(4), 0.2 * np.ones(4)),
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=0,
    )
    model.learn(10_000)
    eval_env = gym.make("FetchReach-v4")
    random_rate = success_rate(lambda obs: eval_env.action_space.sample(), eval_env)
    trained_rate = success_rate(lambda obs: model.predict(obs, deterministic=True)[0], eval_env)
    assert trained_rate >= random_rate + 0.5, f"success {trained_rate:.2f} vs random {random_rate:.2f}"
