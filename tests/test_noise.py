"""Action noise and parameter noise of sb3_ddpg_ext.noise, alone and inside DDPG (issue 3)."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import SMALL
from conftest import small_model as conftest_small_model
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.noise import (
    AdaptiveParamNoise,
    GaussianNoise,
    OUNoise,
    from_sb3_noise,
    make_action_noise,
    noise_std,
)


def small_model(env="Pendulum-v1", **kwargs) -> DDPG:
    """conftest's small model, with the batch of 16 these tests were written with."""
    kwargs.setdefault("batch_size", 16)
    return conftest_small_model(env, **kwargs)


def pendulum_vec(*episode_lengths: int) -> DummyVecEnv:
    return DummyVecEnv([lambda n=n: gym.make("Pendulum-v1", max_episode_steps=n) for n in episode_lengths])


class RecordingOUNoise(OUNoise):
    """OU noise that records its resets (indices and the state right after)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls = 0
        self.resets: list[tuple[int, list[int] | None, np.ndarray]] = []

    def __call__(self) -> np.ndarray:
        self.calls += 1
        return super().__call__()

    def reset(self, indices=None) -> None:
        super().reset(indices)
        if hasattr(self, "resets"):
            self.resets.append((self.calls, None if indices is None else list(indices), self.state))


class SpikyNoise(ActionNoise):
    """An action noise of neither SB3's nor ours: it has no scale."""

    def __call__(self) -> np.ndarray:
        return np.full(1, 0.1, dtype=np.float32)


# --- statistics -----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [1.0, 0.01])
def test_ou_stationary_variance_and_autocorrelation(dt: float):
    """20000 independent chains, run until stationary: variance and lag-1 autocorrelation against the closed forms."""
    sigma, theta, chains = 0.3, 0.15, 20_000
    noise = OUNoise(np.zeros(1), sigma, theta=theta, dt=dt, n_envs=chains, seed=12345)
    a = 1.0 - theta * dt
    burn_in = math.ceil(5.0 / -math.log(a))  # a**(2 * burn_in) = exp(-10): the start is forgotten
    for _ in range(burn_in):
        noise()
    x0 = noise().astype(np.float64)[:, 0]
    x1 = noise().astype(np.float64)[:, 0]

    variance = sigma**2 * dt / (1.0 - (1.0 - theta * dt) ** 2)
    assert noise.stationary_std[0] == pytest.approx(math.sqrt(variance), rel=1e-12)
    assert noise.stationary_std[0] == pytest.approx(sigma / math.sqrt(theta * (2 - theta * dt)), rel=1e-12)
    # The sample variance of n normal draws has a relative standard error sqrt(2 / n) (1% here): allow 5 of them
    assert np.var(x0) == pytest.approx(variance, rel=5 * math.sqrt(2 / chains))
    # Regression estimate of a in x1 = a x0 + e has standard error sqrt((1 - a**2) / n)
    a_hat = float(np.sum(x0 * x1) / np.sum(x0 * x0))
    assert noise.autocorrelation == pytest.approx(a)
    assert abs(a_hat - a) < 5 * math.sqrt((1 - a**2) / chains)
    assert abs(np.corrcoef(x0, x1)[0, 1] - a) < 5 * math.sqrt((1 - a**2) / chains) + 1e-3


def test_ou_std_after_reset_matches_the_transient_formula():
    """With SB3's dt = 0.01 a 200-step episode ends long before the process is stationary."""
    noise = OUNoise(np.zeros(1), 0.3, theta=0.15, dt=0.01, n_envs=20_000, seed=7)
    for _ in range(200):
        x = noise()
    expected = noise.std_after(200)[0]
    assert expected == pytest.approx(0.3 * math.sqrt(0.01 * (1 - 0.9985**400) / (1 - 0.9985**2)))
    assert expected < 0.7 * noise.stationary_std[0]
    assert np.std(x) == pytest.approx(expected, rel=5 * math.sqrt(1 / (2 * 20_000)))
    assert noise.std_after(0)[0] == 0.0


def test_ou_from_stationary_std():
    for dt in (1.0, 0.01):
        noise = OUNoise.from_stationary_std(np.zeros(2), [0.2, 0.4], theta=0.15, dt=dt)
        assert noise.stationary_std == pytest.approx([0.2, 0.4])
        assert noise.sigma == pytest.approx(np.array([0.2, 0.4]) * math.sqrt(0.15 * (2 - 0.15 * dt)))
    with pytest.raises(ValueError, match="theta must be positive"):
        OUNoise.from_stationary_std(np.zeros(1), 0.2, theta=0.0)
    with pytest.raises(ValueError, match="stationary_std"):
        OUNoise.from_stationary_std(np.zeros(1), -0.2)


def test_gaussian_noise_has_the_stated_std():
    sigma = np.array([0.1, 0.2, 0.5])
    samples = GaussianNoise(np.array([0.0, 1.0, -1.0]), sigma, n_envs=50_000, seed=3)().astype(np.float64)
    assert samples.shape == (50_000, 3)
    # The sample std of n normal draws has a relative standard error about sqrt(1 / (2 n))
    assert samples.std(axis=0) == pytest.approx(sigma, rel=5 * math.sqrt(1 / (2 * 50_000)))
    assert samples.mean(axis=0) == pytest.approx([0.0, 1.0, -1.0], abs=5 * 0.5 / math.sqrt(50_000))


def test_scale_multiplies_the_deviation_from_the_mean():
    for cls, kwargs in ((GaussianNoise, {}), (OUNoise, dict(theta=0.15, dt=1.0))):
        mean = np.array([0.5, -0.5])
        full, half = cls(mean, 0.3, seed=1, **kwargs), cls(mean, 0.3, seed=1, **kwargs)
        half.scale = 0.5
        for _ in range(20):
            a, b = full(), half()
            np.testing.assert_allclose(b - mean, 0.5 * (a - mean), rtol=1e-5, atol=1e-7)
        assert half.current_std == pytest.approx(0.5 * full.current_std)
        half.scale = 0.0
        np.testing.assert_allclose(half(), mean, atol=1e-7)


def test_shapes_dtype_and_sb3_equivalence():
    one = OUNoise(np.zeros(3), 0.2, seed=0)
    assert one().shape == (3,) and one().dtype == np.float32
    many = GaussianNoise(np.zeros(3), 0.2, n_envs=4, seed=0)
    assert many().shape == (4, 3)
    # With scale 1 our OU process is SB3's, only with its own generator: same update, same draws
    ours = OUNoise(np.zeros(2), 0.3, theta=0.2, dt=0.05, seed=11)
    theirs = OrnsteinUhlenbeckActionNoise(np.zeros(2), 0.3 * np.ones(2), theta=0.2, dt=0.05)
    draws = np.random.default_rng(11)
    x = np.zeros(2)
    for _ in range(10):
        x = x + 0.2 * (0 - x) * 0.05 + 0.3 * math.sqrt(0.05) * draws.standard_normal((1, 2))[0]
        np.testing.assert_allclose(ours(), x, rtol=1e-6)
    assert theirs().shape == ours().shape


# --- per-env state and resets ----------------------------------------------------------------------------------------


def test_reset_resets_only_the_listed_envs():
    noise = OUNoise(np.zeros(2), 0.5, dt=1.0, initial_noise=[0.1, -0.1], n_envs=3, seed=0)
    for _ in range(10):
        noise()
    before = noise.state
    noise.reset([1])
    after = noise.state
    np.testing.assert_array_equal(after[1], [0.1, -0.1])
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    assert not np.allclose(before[1], [0.1, -0.1])
    noise.reset()
    np.testing.assert_array_equal(noise.state, np.tile([0.1, -0.1], (3, 1)))
    with pytest.raises(ValueError, match=r"indices=\[3\].*n_envs=3"):
        noise.reset([3])


def test_envs_get_independent_noise():
    for noise in (OUNoise(np.zeros(1), 0.3, n_envs=2, seed=0), GaussianNoise(np.zeros(1), 0.3, n_envs=2, seed=0)):
        draws = np.array([noise() for _ in range(50)])
        assert abs(np.corrcoef(draws[:, 0, 0], draws[:, 1, 0])[0, 1]) < 0.5
        assert not np.allclose(draws[:, 0], draws[:, 1])


def test_ending_one_episode_in_ddpg_resets_only_that_env():
    noise = RecordingOUNoise(np.zeros(1), 0.5, dt=1.0, initial_noise=[0.25], n_envs=2)
    model = small_model(pendulum_vec(5, 8), action_noise=noise, learning_starts=1000)
    model.learn(40)
    assert model.action_noise is noise  # not wrapped by SB3
    # All envs are reset only before the first step (seeding from the model, SB3's reset at the start of learn)
    assert all(calls == 0 for calls, indices, _ in noise.resets if indices is None)
    episode_ends = [reset for reset in noise.resets if reset[1] is not None]
    expected = sorted([(t, [0]) for t in range(5, 21, 5)] + [(t, [1]) for t in range(8, 21, 8)])
    assert [(calls, indices) for calls, indices, _ in episode_ends] == expected
    for _, (index,), state in episode_ends:
        other = 1 - index
        assert state[index, 0] == 0.25
        assert state[other, 0] != 0.25


def test_noise_is_sized_to_the_envs_and_not_wrapped():
    model = small_model(pendulum_vec(200, 200, 200), action_noise=GaussianNoise(np.zeros(1), 0.1))
    assert model.action_noise.n_envs == 3
    model.learn(30)
    assert isinstance(model.action_noise, GaussianNoise) and model.action_noise().shape == (3, 1)
    with pytest.raises(ValueError, match="n_envs=2 but the model has 3 envs"):
        small_model(pendulum_vec(200, 200, 200), action_noise=GaussianNoise(np.zeros(1), 0.1, n_envs=2))


def test_our_noise_works_in_sb3_td3_with_several_envs():
    noise = OUNoise(np.zeros(1), 0.2, n_envs=2, seed=0)
    model = TD3("MlpPolicy", pendulum_vec(10, 10), action_noise=noise, learning_starts=5, policy_kwargs=SMALL, seed=0)
    model.learn(30)
    assert model.action_noise is noise and isinstance(noise, VectorizedActionNoise)


def test_sb3_noise_keeps_working_unchanged():
    model = small_model(pendulum_vec(20, 20), action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)))
    model.learn(40, log_interval=1)
    assert isinstance(model.action_noise, VectorizedActionNoise)  # SB3's own wrapping, as before
    assert noise_std(model.action_noise) == pytest.approx(0.1)
    sb3_ou = OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.3 * np.ones(1))
    assert noise_std(sb3_ou) == pytest.approx(OUNoise(np.zeros(1), 0.3).stationary_std[0])


# --- reproducibility --------------------------------------------------------------------------------------------------


def test_same_seed_same_noise_different_seed_different_noise():
    def draws(seed):
        noise = OUNoise(np.zeros(2), 0.3, seed=seed)
        return np.array([noise() for _ in range(20)])

    np.testing.assert_array_equal(draws(1), draws(1))
    assert not np.allclose(draws(1), draws(2))


def test_noise_is_seeded_from_the_model_and_not_from_numpy():
    def model_noise(seed, noise_seed=None):
        model = small_model(action_noise=OUNoise(np.zeros(1), 0.3, seed=noise_seed), seed=seed)
        np.random.seed(999)  # the global generator does not matter
        return np.array([model.action_noise() for _ in range(20)])

    np.testing.assert_array_equal(model_noise(0), model_noise(0))
    assert not np.allclose(model_noise(0), model_noise(1))
    # An explicit seed of the noise wins over the model's
    np.testing.assert_array_equal(model_noise(0, noise_seed=5), model_noise(1, noise_seed=5))


# --- bad input -------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "build, error, match",
    [
        (lambda: OUNoise(np.zeros(1), -0.1), ValueError, r"sigma must be non-negative, got -0.1"),
        (
            lambda: OUNoise(np.zeros(1), [-0.1]),
            ValueError,
            r"sigma must be finite and non-negative, got sigma=\[-0.1\]",
        ),
        (lambda: OUNoise(np.zeros(1), 0.1, theta=-0.15), ValueError, "theta must be non-negative, got -0.15"),
        (lambda: OUNoise(np.zeros(1), 0.1, dt=0.0), ValueError, "dt must be positive, got 0"),
        (lambda: OUNoise(np.zeros(1), 0.1, theta=3.0, dt=1.0), ValueError, r"theta \* dt must be below 2"),
        (lambda: OUNoise(np.zeros(2), [0.1, 0.2, 0.3]), ValueError, r"sigma of shape \(3,\) does not match"),
        (lambda: OUNoise(0.0, 0.1), ValueError, "mean must be an array"),
        (lambda: OUNoise(np.zeros(1), 0.1, initial_noise=[1, 2]), ValueError, "initial_noise of shape"),
        (lambda: GaussianNoise(np.zeros(1), -1.0), ValueError, "sigma must be non-negative, got -1"),
        (lambda: GaussianNoise(np.zeros(1), 0.1, n_envs=0), ValueError, "n_envs must be at least 1, got 0"),
        (lambda: GaussianNoise(np.zeros(1), 0.1, n_envs=1.5), TypeError, "n_envs must be an integer, got 1.5"),
        (lambda: GaussianNoise(np.zeros(1), 0.1, seed=-3), ValueError, "seed must be at least 0, got -3"),
        (lambda: GaussianNoise(np.zeros(1), 0.1, seed=1.0), TypeError, "seed must be a non-negative integer"),
        (lambda: make_action_noise("uniform", 0.1, 1), ValueError, "unknown noise_type 'uniform'"),
        (lambda: AdaptiveParamNoise(initial_std=-0.1), ValueError, "initial_std must be positive, got -0.1"),
        (
            lambda: AdaptiveParamNoise(adaptation_coefficient=0.9),
            ValueError,
            "adaptation_coefficient must be > 1, got 0.9",
        ),
        (lambda: AdaptiveParamNoise(adaptation_interval=0), ValueError, "adaptation_interval must be at least 1"),
        (lambda: AdaptiveParamNoise(batch_size=-2), ValueError, "batch_size must be at least 1, got -2"),
        (lambda: OUNoise.from_stationary_std(np.zeros(1), 0.2, dt=-1), ValueError, "dt must be positive, got -1"),
    ],
)
def test_bad_noise_arguments_name_the_value(build, error, match):
    with pytest.raises(error, match=match):
        build()


def test_bad_scale():
    noise = GaussianNoise(np.zeros(1), 0.1)
    with pytest.raises(ValueError, match=r"got -0\.5"):
        noise.scale = -0.5
    with pytest.raises(TypeError, match="number"):
        noise.scale = "big"  # type: ignore[assignment]


def test_bad_noise_for_the_model():
    with pytest.raises(ValueError, match=r"shape \(2,\).*action space.*shape \(1,\)"):
        small_model(action_noise=OUNoise(np.zeros(2), 0.1))
    with pytest.raises(TypeError, match=r"noise_schedule needs an action noise with a scale.*SpikyNoise"):
        small_model(action_noise=SpikyNoise(), noise_schedule="lin_1")
    with pytest.raises(ValueError, match="no noise to scale"):
        small_model(noise_schedule="lin_1")
    with pytest.raises(ValueError, match="unknown schedule 'lin-1'"):
        small_model(action_noise=OUNoise(np.zeros(1), 0.1), noise_schedule="lin-1")
    with pytest.raises(TypeError, match="param_noise must be"):
        small_model(param_noise="adaptive")


def test_make_action_noise_follows_the_zoo():
    space = gym.spaces.Box(-1, 1, (2,))
    normal = make_action_noise("normal", 0.1, space)
    assert isinstance(normal, GaussianNoise) and normal.sigma == pytest.approx([0.1, 0.1])
    ou = make_action_noise(" ornstein-uhlenbeck", 0.5, 2, n_envs=3, theta=0.2)
    assert isinstance(ou, OUNoise) and ou.sigma == pytest.approx([0.5, 0.5]) and ou.theta == 0.2 and ou.n_envs == 3


# --- schedule and logging in DDPG ------------------------------------------------------------------------------------


def test_schedule_drives_the_scale_and_is_logged(tmp_path):
    noise = GaussianNoise(np.zeros(1), 0.2)
    model = small_model(pendulum_vec(20), action_noise=noise, noise_schedule="lin_1_0.1", learning_starts=1000)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(100, log_interval=1)
    assert noise.scale == pytest.approx(1 - 0.9 * 99 / 100)  # set before the last (100th) step
    rows = np.genfromtxt(tmp_path / "progress.csv", delimiter=",", names=True)
    scale, std = rows["rolloutnoise_scale"], rows["rolloutnoise_std"]
    assert len(scale) == 5 and np.all(np.diff(scale) < 0)
    np.testing.assert_allclose(std, 0.2 * scale)
    np.testing.assert_allclose(scale, 1 - 0.9 * np.array([19, 39, 59, 79, 99]) / 100)


def test_second_learn_call_continues_the_schedule():
    noise = GaussianNoise(np.zeros(1), 0.2)
    model = small_model(pendulum_vec(20), action_noise=noise, noise_schedule="lin_1", learning_starts=1000)
    model.learn(50)
    seen: list[float] = []
    original = noise.__call__

    class Spy(GaussianNoise):
        def __call__(self):
            seen.append(self.scale)
            return original()

    noise.__class__ = Spy
    model.learn(50, reset_num_timesteps=False)
    # progress_remaining = 1 - num_timesteps / (50 + 50), from the first step of the second call
    assert seen[0] == pytest.approx(0.5) and seen[-1] == pytest.approx(0.01)


# --- parameter noise -----------------------------------------------------------------------------------------------


def test_param_noise_adaptation_rule():
    noise = AdaptiveParamNoise(initial_std=0.1, target_action_std=0.2, adaptation_coefficient=1.5)
    noise.adapt(0.3)
    assert noise.std == pytest.approx(0.1 / 1.5)
    noise.adapt(0.1)
    noise.adapt(0.1)
    assert noise.std == pytest.approx(0.1 * 1.5)


def test_param_noise_perturbs_all_but_normalisation_layers():
    actor = nn.Sequential(nn.Linear(3, 8), nn.LayerNorm(8), nn.ReLU(), nn.Linear(8, 1))
    noise = AdaptiveParamNoise(initial_std=0.5, seed=0)
    noise.bind(actor)
    noise.perturb(actor)
    perturbed = dict(noise.perturbed_actor.named_parameters())
    for name, param in actor.named_parameters():
        changed = not th.equal(param, perturbed[name])
        assert changed == (not name.startswith("1.")), name


def test_param_noise_in_ddpg_adapts_and_acts_with_the_perturbed_actor(tmp_path):
    model = small_model(
        pendulum_vec(25),
        param_noise=AdaptiveParamNoise(initial_std=0.05, target_action_std=0.3, adaptation_interval=10),
        policy_kwargs=dict(net_arch=[16, 16], layer_norm=True),
    )
    model.set_logger(configure(str(tmp_path), ["csv"]))
    param_noise = model.exploration.param_noise
    model.learn(100, log_interval=1)
    # The distance starts well below the target, so the adaptations (one every 10 steps) grow the std
    assert param_noise.std > 0.05
    assert param_noise.last_distance > 0
    obs = th.as_tensor(model.env.reset(), dtype=th.float32)
    with th.no_grad():
        assert not th.allclose(model.actor(obs), param_noise.perturbed_actor(obs))
    rows = np.genfromtxt(tmp_path / "progress.csv", delimiter=",", names=True)
    assert np.all(np.isfinite(rows["rolloutparam_noise_std"][1:]))
    # the action taken is the perturbed actor's
    model._last_obs = model.env.reset()
    action, buffer_action = model._sample_action(learning_starts=0, action_noise=None, n_envs=1)
    with th.no_grad():
        expected = param_noise.perturbed_actor(th.as_tensor(model._last_obs)).numpy()
    np.testing.assert_allclose(buffer_action, expected, rtol=1e-6)
    np.testing.assert_allclose(action, 2.0 * expected, rtol=1e-6)  # Pendulum's torque is in [-2, 2]


def test_param_noise_as_a_number_with_action_noise_and_schedule():
    model = small_model(
        pendulum_vec(20),
        param_noise=0.1,
        action_noise=OUNoise(np.zeros(1), 0.1),
        noise_schedule="lin_1_0.5",
    )
    model.learn(60)
    assert model.exploration.param_noise.target_action_std == 0.1
    assert model.exploration.param_noise.target == pytest.approx(0.1 * (1 - 0.5 * 59 / 60))


# --- argument types: NumPy scalars accepted, booleans refused (sb3_ddpg_ext.common.validation)
# ----------------------------


def test_numpy_scalars_are_accepted_where_numbers_are():
    param = AdaptiveParamNoise(
        initial_std=np.float32(0.1),
        target_action_std=np.float64(0.3),
        adaptation_coefficient=np.float32(1.5),
        adaptation_interval=np.int64(5),
        batch_size=np.int32(8),
        seed=np.uint32(3),
    )
    assert param.initial_std == pytest.approx(0.1) and type(param.initial_std) is float
    assert (param.adaptation_interval, param.batch_size) == (5, 8) and type(param.adaptation_interval) is int
    ou = OUNoise(
        np.zeros(1), np.float32(0.2), theta=np.float32(0.2), dt=np.float64(0.05), n_envs=np.int64(2), seed=np.int8(1)
    )
    assert (ou.theta, ou.n_envs) == (pytest.approx(0.2), 2) and type(ou.theta) is float and type(ou.n_envs) is int
    gaussian = GaussianNoise(np.zeros(2), np.float16(0.5), seed=np.uint64(4))
    assert gaussian.sigma == pytest.approx([0.5, 0.5])
    gaussian.scale = np.float32(0.25)
    assert gaussian.scale == 0.25 and type(gaussian.scale) is float
    assert OUNoise.from_stationary_std(np.zeros(1), np.float32(0.3), theta=np.float64(0.15)).stationary_std == (
        pytest.approx([0.3])
    )
    # arrays work as before
    assert GaussianNoise(np.zeros(2), [0.1, 0.2]).sigma == pytest.approx([0.1, 0.2])
    assert OUNoise(np.zeros(2), np.array([0.1, 0.2], dtype=np.float32)).sigma == pytest.approx([0.1, 0.2])


@pytest.mark.parametrize(
    "build",
    [
        lambda: AdaptiveParamNoise(initial_std=True),
        lambda: AdaptiveParamNoise(target_action_std=np.True_),
        lambda: AdaptiveParamNoise(adaptation_coefficient=True),
        lambda: AdaptiveParamNoise(adaptation_interval=True),
        lambda: AdaptiveParamNoise(batch_size=True),
        lambda: AdaptiveParamNoise(seed=True),
        lambda: GaussianNoise(np.zeros(1), True),
        lambda: GaussianNoise(np.zeros(1), [True]),
        lambda: GaussianNoise(np.zeros(1), 0.1, n_envs=True),
        lambda: OUNoise(np.zeros(1), 0.1, theta=True),
        lambda: OUNoise(np.zeros(1), 0.1, dt=True),
        lambda: OUNoise(np.zeros(1), "0.1"),
        lambda: OUNoise(np.zeros(1), ["a"]),
    ],
)
def test_booleans_and_strings_are_refused_where_numbers_are_meant(build):
    with pytest.raises(TypeError, match="must be"):
        build()


def test_scale_refuses_booleans():
    noise = GaussianNoise(np.zeros(1), 0.1)
    with pytest.raises(TypeError, match=r"noise scale must be a number.*True"):
        noise.scale = True


# --- SB3's noise classes with a schedule: converted to ours ---------------------------------------------------------


def test_from_sb3_noise_keeps_the_parameters():
    normal = from_sb3_noise(NormalActionNoise(np.array([0.1, -0.1]), np.array([0.2, 0.3]), dtype=np.float64))
    assert isinstance(normal, GaussianNoise) and not normal.seeded and normal.n_envs == 1
    np.testing.assert_array_equal(normal.mean, [0.1, -0.1])
    np.testing.assert_array_equal(normal.sigma, [0.2, 0.3])
    assert normal().dtype == np.float64

    sb3_ou = OrnsteinUhlenbeckActionNoise(np.zeros(2), 0.3 * np.ones(2), theta=0.2, dt=0.05, initial_noise=[0.1, 0.2])
    sb3_ou.noise_prev = np.array([0.5, -0.5])  # mid-episode
    ou = from_sb3_noise(sb3_ou)
    assert isinstance(ou, OUNoise) and (ou.theta, ou.dt) == (0.2, 0.05)
    np.testing.assert_array_equal(ou.sigma, [0.3, 0.3])
    np.testing.assert_array_equal(ou.initial_noise, [0.1, 0.2])
    np.testing.assert_array_equal(ou.state, [[0.5, -0.5]])  # the process goes on where it was
    ou.reset()
    np.testing.assert_array_equal(ou.state, [[0.1, 0.2]])
    # SB3 resets its OU process to 0, not to the mean, without initial_noise: so does the converted one
    shifted = from_sb3_noise(OrnsteinUhlenbeckActionNoise(np.ones(1), 0.3 * np.ones(1)))
    shifted.reset()
    np.testing.assert_array_equal(shifted.state, [[0.0]])
    # a scalar mean (which SB3 accepts) gets the action's shape when it is known
    assert from_sb3_noise(NormalActionNoise(0.0, 0.1), action_shape=(3,)).shape == (3,)


def test_from_sb3_noise_unwraps_sb3_vectorized_noise():
    wrapped = VectorizedActionNoise(OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.3 * np.ones(1)), n_envs=3)
    for i, member in enumerate(wrapped.noises):
        member.noise_prev = np.array([0.1 * i])
    ou = from_sb3_noise(wrapped)
    assert isinstance(ou, OUNoise) and ou.n_envs == 3 and ou().shape == (3, 1)
    np.testing.assert_allclose(ou.state[:, 0], [0.0, 0.1, 0.2], atol=0.2)  # the states, advanced one step
    gaussian = from_sb3_noise(VectorizedActionNoise(NormalActionNoise(np.zeros(2), 0.1 * np.ones(2)), n_envs=2))
    assert isinstance(gaussian, GaussianNoise) and gaussian.n_envs == 2


def test_from_sb3_noise_returns_other_noises_as_given():
    class SubclassedNormal(NormalActionNoise):
        pass

    ours = GaussianNoise(np.zeros(1), 0.1)
    others = [None, ours, SpikyNoise(), SubclassedNormal(np.zeros(1), np.ones(1))]
    others.append(VectorizedActionNoise(SpikyNoise(), n_envs=2))
    for noise in others:
        assert from_sb3_noise(noise) is noise


class ScaleRecorder(BaseCallback):
    """Records (num_timesteps before the step, the action noise's scale) at every step."""

    def __init__(self):
        super().__init__()
        self.record: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        self.record.append((self.num_timesteps - self.training_env.num_envs, self.model.action_noise.scale))
        return True


def sb3_noise(kind: str) -> ActionNoise:
    if kind == "normal":
        return NormalActionNoise(np.zeros(1), 0.2 * np.ones(1))
    return OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.2 * np.ones(1), theta=0.3, dt=0.1)


@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("kind", ["normal", "ornstein-uhlenbeck"])
def test_sb3_noise_with_a_schedule_becomes_ours_and_follows_it(kind: str, n_envs: int):
    env = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=0)
    model = small_model(env, action_noise=sb3_noise(kind), noise_schedule="lin_1_0.1")
    noise = model.action_noise
    assert type(noise) is (GaussianNoise if kind == "normal" else OUNoise)
    np.testing.assert_array_equal(noise.sigma, [0.2])
    if kind == "ornstein-uhlenbeck":
        assert (noise.theta, noise.dt) == (0.3, 0.1)
    assert noise.n_envs == n_envs and noise.seeded  # sized to the envs, seeded from the model's seed
    recorder = ScaleRecorder()
    total = 60
    model.learn(total, callback=recorder)
    assert model.action_noise is noise  # not wrapped by SB3 at learn
    assert len(recorder.record) == total // n_envs
    for before, scale in recorder.record:
        assert scale == pytest.approx(1 - 0.9 * before / total)
    assert recorder.record[-1][1] < 0.2
    assert noise_std(noise) == pytest.approx(noise.current_std[0])


def test_scheduled_sb3_noise_is_seeded_from_the_model():
    def draws(seed: int) -> np.ndarray:
        model = small_model(action_noise=sb3_noise("normal"), noise_schedule="lin_1", seed=seed)
        np.random.seed(0)  # the global generator, which SB3's noise draws from, does not matter any more
        return np.array([model.action_noise() for _ in range(10)])

    np.testing.assert_array_equal(draws(1), draws(1))
    assert not np.allclose(draws(1), draws(2))


def test_loading_with_a_schedule_converts_sb3_noise(tmp_path):
    """Trained unscheduled (SB3 wraps its noise for 2 envs), loaded with a schedule: converted, for 2 envs."""
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    model = small_model(env, action_noise=sb3_noise("ornstein-uhlenbeck"))
    model.learn(20)
    assert type(model.action_noise) is VectorizedActionNoise  # SB3's own wrapping, untouched without a schedule
    model.save(tmp_path / "model.zip")
    loaded = DDPG.load(tmp_path / "model.zip", env=make_vec_env("Pendulum-v1", n_envs=2), noise_schedule="lin_0.5")
    assert isinstance(loaded.action_noise, OUNoise) and loaded.action_noise.n_envs == 2
    loaded.learn(20, reset_num_timesteps=False)
    assert loaded.action_noise.scale < 0.5
