"""
Colored action noise (issue 30; Eberhard et al. 2023): the spectrum, each step's std, seeding, one sequence per env and
per episode, the scale, the checks; saved and loaded (weights-only too), resumed exactly from a checkpoint; through
YAML (``noise_type: pink``), the search space (``noise_beta``) and SB3's TD3.
"""

import math
import random

import gymnasium as gym
import numpy as np
import optuna
import pytest
import torch as th
from conftest import SMALL
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.config import HyperparamsError, parse_entry
from sb3_ddpg_ext.noise import ColoredNoise, GaussianNoise, PinkNoise, make_action_noise, noise_std
from sb3_ddpg_ext.noise.colored import MAX_BETA, MAX_HORIZON, powerlaw_sequence
from sb3_ddpg_ext.persistence.checkpoint import RunCheckpointCallback, load_checkpoint
from sb3_ddpg_ext.run.build import build_run, episode_horizon, make_env, make_model, resolve_config
from sb3_ddpg_ext.tuning.space import default_space
from sb3_ddpg_ext.tuning.space_file import load_space

ENTRY = """
Pendulum-v1:
  n_timesteps: {steps}
  policy: 'MlpPolicy'
  learning_starts: 100
  batch_size: 32
  buffer_size: 2000
  noise_type: 'pink'
  noise_std: 0.5
  noise_schedule: 'lin_1_0.2'
  policy_kwargs: "dict(net_arch=[16, 16])"
"""


def draws(noise: ColoredNoise, steps: int) -> np.ndarray:
    return np.stack([noise() for _ in range(steps)])


def same_state(a: ColoredNoise, b: ColoredNoise) -> bool:
    sa, sb = a.get_state(), b.get_state()
    return sa["generator"] == sb["generator"] and all(
        np.array_equal(sa[key], sb[key]) for key in ("sequences", "steps", "scale")
    )


# --- the sequences ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("beta", [0.0, 0.5, 1.0, 2.0])
def test_the_spectrum_falls_as_one_over_f_to_the_beta(beta):
    """The log-log slope of the mean periodogram of 64 sequences of 1024 steps is -beta, within 0.1."""
    horizon = 1024
    noise = ColoredNoise(np.zeros(1), 1.0, beta=beta, horizon=horizon, n_envs=64, seed=3)
    sequences = draws(noise, horizon)[:, :, 0].T  # (env, step): each env's one sequence
    periodogram = np.mean(np.abs(np.fft.rfft(sequences, axis=1)) ** 2, axis=0)
    frequencies = np.fft.rfftfreq(horizon)
    slope = np.polyfit(np.log(frequencies[1:-1]), np.log(periodogram[1:-1]), 1)[0]
    assert slope == pytest.approx(-beta, abs=0.1)


@pytest.mark.parametrize("beta, horizon", [(0.0, 64), (1.0, 64), (2.0, 65), (1.0, 2), (2.0, 1)])
def test_every_step_has_std_sigma(beta, horizon):
    """4000 independent sequences: the variance at the first and the last step is sigma**2 (within 5 standard errors),
    for odd and even lengths and the shortest ones."""
    sigma, chains = 0.3, 4000
    noise = ColoredNoise(np.zeros(1), sigma, beta=beta, horizon=horizon, n_envs=chains, seed=11)
    values = draws(noise, horizon)[:, :, 0]
    for step in (0, horizon - 1):
        assert np.var(values[step]) == pytest.approx(sigma**2, abs=5 * sigma**2 * math.sqrt(2 / chains))
    assert np.all(noise.stationary_std == sigma) and noise_std(noise) == pytest.approx(sigma)


def test_white_colored_noise_is_uncorrelated_and_pink_is_correlated():
    white = draws(ColoredNoise(np.zeros(1), 1.0, beta=0.0, horizon=1000, seed=0), 1000)[:, 0]
    pink = draws(PinkNoise(np.zeros(1), 1.0, horizon=1000, seed=0), 1000)[:, 0]
    lag1 = [np.corrcoef(x[:-1], x[1:])[0, 1] for x in (white, pink)]
    assert abs(lag1[0]) < 4 / math.sqrt(1000) and lag1[1] > 0.3


def test_a_sequence_is_played_one_step_per_call_and_renewed_when_it_runs_out():
    noise = ColoredNoise(np.zeros(2), 1.0, beta=1.0, horizon=4, seed=5, dtype=np.float64)
    values = draws(noise, 10)
    # The same generator gives the same sequences: the first two whole, the third's first two steps
    rng = np.random.default_rng(5)
    expected = np.concatenate([powerlaw_sequence(rng, 1.0, 4, (2,)) for _ in range(3)])[:10]
    np.testing.assert_array_equal(values, expected)
    assert list(noise.get_state()["steps"]) == [2]


# --- seeding, envs, resets, scale -------------------------------------------------------------------------------------


def test_same_seed_same_noise_different_seed_different():
    def make(seed):
        return ColoredNoise(np.zeros(1), 0.2, beta=1.0, horizon=50, n_envs=2, seed=seed)

    np.testing.assert_array_equal(draws(make(1), 120), draws(make(1), 120))
    assert not np.allclose(draws(make(1), 120), draws(make(2), 120))
    reseeded = make(1)
    draws(reseeded, 7)
    reseeded.seed(1)  # reseeds and starts new sequences
    np.testing.assert_array_equal(draws(reseeded, 120), draws(make(1), 120))


def test_envs_have_their_own_sequences_and_shapes():
    one = ColoredNoise(np.zeros((2, 3)), 0.1, beta=1.0, horizon=10)
    assert one().shape == (2, 3) and one().dtype == np.float32
    many = ColoredNoise(np.zeros(1), 1.0, beta=1.0, horizon=500, n_envs=3, seed=0)
    values = draws(many, 500)
    assert values.shape == (500, 3, 1)
    correlations = np.corrcoef(values[:, :, 0].T)
    assert np.all(np.abs(correlations[np.triu_indices(3, 1)]) < 0.5) and not np.allclose(values[:, 0], values[:, 1])


def test_reset_starts_a_new_sequence_for_the_listed_envs_only():
    reset, kept = (ColoredNoise(np.zeros(1), 1.0, beta=1.0, horizon=20, n_envs=2, seed=4) for _ in range(2))
    before = draws(reset, 5)
    np.testing.assert_array_equal(before, draws(kept, 5))
    reset.reset([1])
    assert list(reset.get_state()["steps"]) == [5, 20]  # env 1's sequence is used up: a new one at its next step
    after, twin = draws(reset, 3), draws(kept, 3)
    np.testing.assert_array_equal(after[:, 0], twin[:, 0])  # env 0 plays on in its sequence
    assert not np.allclose(after[:, 1], twin[:, 1])  # env 1 plays a fresh one
    with pytest.raises(ValueError, match="n_envs=2"):
        reset.reset([2])


def test_ddpg_resets_the_sequence_of_the_env_whose_episode_ended():
    env = DummyVecEnv([lambda n=n: gym.make("Pendulum-v1", max_episode_steps=n) for n in (5, 7)])
    noise = ColoredNoise(np.zeros(1), 0.3, beta=1.0, horizon=100)
    model = DDPG("MlpPolicy", env, action_noise=noise, learning_starts=0, policy_kwargs=SMALL, seed=0)
    model.learn(24)  # 12 steps per env: env 0 reset after 5 and 10 steps, env 1 after 7
    assert model.action_noise is noise and noise.n_envs == 2
    assert list(noise.get_state()["steps"]) == [2, 5]


def test_scale_multiplies_the_deviation_from_the_mean():
    def make():
        return ColoredNoise(np.full(1, 0.5), 0.2, beta=1.0, horizon=30, seed=9, dtype=np.float64)

    full, half = make(), make()
    half.scale = 0.5
    np.testing.assert_allclose(draws(half, 40) - 0.5, 0.5 * (draws(full, 40) - 0.5))
    assert half.current_std == pytest.approx([0.1])
    with pytest.raises(ValueError, match="noise scale"):
        half.scale = -1


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(beta=-1), ValueError, r"beta must be in \[0, 2\], got -1"),
        (dict(beta=math.nan), ValueError, "beta must be a finite number"),
        (dict(beta=math.inf), ValueError, "beta must be a finite number"),
        (dict(beta=MAX_BETA + 0.5), ValueError, r"beta must be in \[0, 2\], got 2.5"),
        (dict(beta=True), TypeError, "beta must be a number"),
        (dict(beta="pink"), TypeError, "beta must be a number"),
        (dict(horizon=0), ValueError, "horizon must be at least 1, got 0"),
        (dict(horizon=-5), ValueError, "horizon must be at least 1"),
        (dict(horizon=2.5), TypeError, "horizon must be an integer"),
        (dict(horizon=True), TypeError, "horizon must be an integer"),
        (dict(horizon=MAX_HORIZON + 1), ValueError, f"horizon must be at most {MAX_HORIZON}"),
        (dict(sigma=-0.1), ValueError, "sigma must be non-negative, got -0.1"),
        (dict(mean=0.0), ValueError, "mean must be an array"),
        (dict(n_envs=0), ValueError, "n_envs must be at least 1"),
    ],
)
def test_bad_arguments_are_refused_naming_the_value(kwargs, error, match):
    arguments = {**dict(mean=np.zeros(1), sigma=0.1, beta=1.0, horizon=10), **kwargs}
    with pytest.raises(error, match=match):
        ColoredNoise(**arguments)


def test_pink_noise_is_colored_noise_of_beta_one():
    pink, colored = PinkNoise(np.zeros(1), 0.2, horizon=40, seed=2), ColoredNoise(np.zeros(1), 0.2, 1.0, 40, seed=2)
    assert pink.beta == 1.0 and "beta" not in pink.get_params()
    np.testing.assert_array_equal(draws(pink, 50), draws(colored, 50))
    with pytest.raises(ValueError, match="horizon must be at least 1"):
        PinkNoise(np.zeros(1), 0.2, horizon=0)


def test_make_action_noise_builds_colored_and_pink_noise():
    colored = make_action_noise("colored", 0.3, 2, beta=0.5, horizon=100, n_envs=2, seed=0)
    assert type(colored) is ColoredNoise and (colored.beta, colored.horizon, colored.n_envs) == (0.5, 100, 2)
    pink = make_action_noise("pink", 0.3, 2, horizon=100)
    assert type(pink) is PinkNoise and np.all(pink.sigma == 0.3)
    with pytest.raises(TypeError, match=r"horizon \(the episode length\) and beta"):
        make_action_noise("colored", 0.3, 2, horizon=100)
    with pytest.raises(TypeError, match="pink noise is colored noise of beta 1"):
        make_action_noise("pink", 0.3, 2, horizon=100, beta=2.0)
    with pytest.raises(ValueError, match="beta must be in"):
        make_action_noise("colored", 0.3, 2, beta=-1, horizon=100)


# --- state, saving, resuming ------------------------------------------------------------------------------------------


def test_get_state_and_set_state_continue_exactly_and_check_what_they_take():
    noise = ColoredNoise(np.zeros(2), 0.3, beta=1.5, horizon=25, n_envs=3, seed=8)
    draws(noise, 31)
    noise.reset([0])
    twin = ColoredNoise(**noise.get_params())
    twin.set_state(noise.get_state())
    np.testing.assert_array_equal(draws(twin, 60), draws(noise, 60))
    state = noise.get_state()
    for change, error, match in [
        (dict(steps=np.array([0, 26, 3])), ValueError, "steps must be from 0 to the horizon 25"),
        (dict(steps=np.array([0.5, 1.0, 2.0])), TypeError, "steps must be 3 integers"),
        (dict(sequences=np.zeros((3, 24, 2))), ValueError, r"sequences must be finite, of shape \(3, 25, 2\)"),
        (dict(sequences=np.full((3, 25, 2), np.nan)), ValueError, "sequences must be finite"),
        (dict(generator={"bit_generator": "os.system"}), ValueError, "generator must be a bit generator's state"),
        (dict(scale=-1.0), ValueError, "scale must be non-negative"),
        (dict(seeded=1), TypeError, "seeded must be True or False"),
    ]:
        with pytest.raises(error, match=match):
            twin.set_state({**state, **change})
    with pytest.raises(ValueError, match=r"lacks the keys \['steps'\]"):
        twin.set_state({key: value for key, value in state.items() if key != "steps"})
    np.testing.assert_array_equal(draws(twin, 5), draws(noise, 5))  # a refused state changed nothing


@pytest.mark.parametrize("weights_only", [True, False])
def test_a_saved_model_loads_with_its_noise_and_acts_identically(tmp_path, weights_only):
    env = make_vec_env(lambda: gym.make("Pendulum-v1", max_episode_steps=30), n_envs=2)
    noise = ColoredNoise(np.zeros(1), 0.4, beta=0.7, horizon=30, n_envs=2)
    model = DDPG("MlpPolicy", env, action_noise=noise, noise_schedule="lin_1_0.5", learning_starts=20,
                 batch_size=16, policy_kwargs=SMALL, seed=3)  # fmt: skip
    model.learn(75)
    model.save(tmp_path / "model.zip")
    loaded = DDPG.load(tmp_path / "model.zip", weights_only=weights_only)
    restored = loaded.action_noise
    assert type(restored) is ColoredNoise and restored.get_params().keys() == noise.get_params().keys()
    assert (restored.beta, restored.horizon, restored.n_envs, restored.scale) == (0.7, 30, 2, noise.scale)
    assert same_state(restored, noise)
    observations = np.random.default_rng(0).uniform(-1, 1, size=(6, 3)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(observations, deterministic=True)[0],
                                  model.predict(observations, deterministic=True)[0])  # fmt: skip
    np.testing.assert_array_equal(draws(restored, 70), draws(noise, 70))


def edit_noise_in_manifest(path, edit) -> None:
    """Change the action noise's entry of a model file's manifest (as a hostile file would)."""
    import json
    import zipfile

    with zipfile.ZipFile(path) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    manifest = json.loads(contents["manifest.json"])
    edit(manifest["action_noise"])
    contents["manifest.json"] = json.dumps(manifest).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in contents.items():
            archive.writestr(name, data)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda noise: noise.update(beta=-1.0), r"beta must be in \[0, 2\], got -1"),
        (lambda noise: noise.update(horizon=0), "horizon must be at least 1"),
        (lambda noise: noise.update(n_envs=60000), r"sequences of shape \(60000, 20, 1\) expected"),
        (lambda noise: noise.update(horizon=100000), r"sequences of shape \(1, 100000, 1\) expected"),
        (lambda noise: noise["steps"].update(data=[21]), "steps must be from 0 to the horizon 20"),
        (lambda noise: noise["sequences"].update(data=["nan"] * 20), "sequences must be finite"),
        (lambda noise: noise.pop("sequences"), r"sequences of shape \(1, 20, 1\) expected"),
        (lambda noise: noise["generator"].update(bit_generator="MT19937"), "bit generator must be one of"),
    ],
)
def test_a_hostile_colored_noise_in_a_manifest_is_refused(tmp_path, edit, match):
    from sb3_ddpg_ext.persistence.manifest import ModelFileError

    noise = ColoredNoise(np.zeros(1), 0.2, beta=1.0, horizon=20)
    model = DDPG("MlpPolicy", "Pendulum-v1", action_noise=noise, learning_starts=5, policy_kwargs=SMALL, seed=0)
    model.learn(12)
    model.save(tmp_path / "model.zip")
    edit_noise_in_manifest(tmp_path / "model.zip", edit)
    with pytest.raises(ModelFileError, match=match):
        DDPG.load(tmp_path / "model.zip")


class StopAt(BaseCallback):
    """Stops training at a step, as a kill would (nothing is saved at that point)."""

    def __init__(self, step: int):
        super().__init__()
        self.step = step

    def _on_step(self) -> bool:
        return self.num_timesteps < self.step


def colored_model(n_envs: int = 2) -> DDPG:
    env = make_vec_env(lambda: gym.make("Pendulum-v1", max_episode_steps=60), n_envs=n_envs, seed=1)
    return DDPG(
        "MlpPolicy",
        env,
        action_noise=PinkNoise(np.zeros(1), 0.3, horizon=60),
        noise_schedule="lin_1_0.1",
        learning_starts=50,
        batch_size=32,
        buffer_size=2000,
        policy_kwargs=SMALL,
        seed=3,
    )


def test_a_run_stopped_between_checkpoints_resumes_bit_exactly(tmp_path):
    """Stopped at a random step (the checkpoint before it mid-sequence, mid-episode), resumed: the same weights and
    the same noise state as the run never stopped."""
    total = 600
    whole = colored_model()
    whole.learn(total)
    stopped = colored_model()
    stop = random.Random().randrange(250, 550)
    stopped.learn(total, callback=[RunCheckpointCallback(100, tmp_path / "ckpt"), StopAt(stop)])
    env = make_vec_env(lambda: gym.make("Pendulum-v1", max_episode_steps=60), n_envs=2, seed=1)
    resumed, restore, _ = load_checkpoint(tmp_path / "ckpt", DDPG, env)
    resumed.learn(total - resumed.num_timesteps, callback=[restore], reset_num_timesteps=False)
    assert resumed.num_timesteps == total and type(resumed.action_noise) is PinkNoise
    assert all(
        th.equal(x, y) for x, y in zip(whole.policy.state_dict().values(), resumed.policy.state_dict().values())
    ), f"stopped at {stop}"
    assert same_state(resumed.action_noise, whole.action_noise)


KILLED_ENTRY = """
Pendulum-v1:
  n_timesteps: 1000
  policy: 'MlpPolicy'
  n_envs: 2
  learning_starts: 100
  batch_size: 32
  buffer_size: 5000
  noise_type: 'colored'
  noise_beta: 1.5
  noise_std: 0.3
  noise_schedule: 'lin_1_0.1'
  policy_kwargs: "dict(net_arch=[16, 16])"
"""


@pytest.mark.slow
def test_sigkill_then_resume_from_the_command_line_is_bit_identical(tmp_path):
    """``sb3-ddpg-ext train`` killed with SIGKILL after a random checkpoint, then ``--resume``: the same weights and
    the same colored noise state (sequences, positions, generator) as the run never killed."""
    import signal
    import subprocess
    import sys
    import time

    from sb3_ddpg_ext.persistence.checkpoint import latest_checkpoint
    from sb3_ddpg_ext.run.folder import RunFolder

    entry = tmp_path / "entry.yml"
    entry.write_text(KILLED_ENTRY)

    def train(folder: str) -> list[str]:
        return [sys.executable, "-m", "sb3_ddpg_ext.cli", "train", "--hyperparams", str(entry), "--log-folder",
                str(tmp_path / folder), "--save-freq", "200", "--eval-freq", "10000", "--n-eval-episodes", "1",
                "--seed", "2", "--no-progress-bar"]  # fmt: skip

    whole = subprocess.run(train("whole"), capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr
    run = tmp_path / "killed" / "ddpg_ext" / "Pendulum-v1_1"
    process = subprocess.Popen(train("killed"), stdout=subprocess.DEVNULL)
    target = random.Random().choice([200, 400, 600])
    deadline = time.time() + 240
    while process.poll() is None and time.time() < deadline:
        latest = latest_checkpoint(run / "checkpoints")
        if latest is not None and int(latest.name.split("_")[1]) >= target:
            break
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait()
    if process.returncode == 0 or RunFolder(run).status == "completed":
        pytest.skip("the run finished before the kill")
    resumed = subprocess.run(
        [sys.executable, "-m", "sb3_ddpg_ext.cli", "train", "--resume", str(run), "--no-progress-bar"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    reference = DDPG.load(tmp_path / "whole" / "ddpg_ext" / "Pendulum-v1_1" / "model.zip")
    model = DDPG.load(run / "model.zip")
    assert all(
        th.equal(x, y) for x, y in zip(reference.policy.state_dict().values(), model.policy.state_dict().values())
    )
    assert type(model.action_noise) is ColoredNoise and model.action_noise.beta == 1.5
    assert same_state(model.action_noise, reference.action_noise), f"killed after the checkpoint at {target}"


# --- YAML, the command line, tune, TD3 --------------------------------------------------------------------------------


def test_yaml_pink_noise_trains_through_the_command_line_and_saves(tmp_path, capsys):
    path = tmp_path / "pink.yml"
    path.write_text(ENTRY.format(steps=300))
    arguments = ["--env", "Pendulum-v1", "--hyperparams", str(path), "--n-eval-episodes", "1", "--no-progress-bar"]
    assert main(["train", "--log-folder", str(tmp_path / "logs"), *arguments]) == 0
    model = DDPG.load(tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1" / "model.zip")  # weights-only
    noise = model.action_noise
    assert type(noise) is PinkNoise and noise.horizon == 200  # Pendulum-v1's max_episode_steps
    assert np.all(noise.sigma == 0.5) and noise.scale < 1  # the schedule drove it
    assert list(noise.get_state()["steps"]) == [100]  # 300 steps (SB3 adds the noise from the first): 1.5 sequences


@pytest.mark.parametrize(
    "lines, message",
    [
        ("noise_type: 'colored'\n  noise_std: 0.5\n  noise_beta: -1", "key 'noise_beta': noise_beta must be in [0, 2]"),
        ("noise_type: 'colored'\n  noise_std: 0.5\n  noise_beta: .nan", "noise_beta must be a finite number"),
        ("noise_type: 'colored'\n  noise_std: 0.5\n  noise_beta: 2.5", "noise_beta must be in [0, 2], got 2.5"),
        ("noise_type: 'colored'\n  noise_std: 0.5", "key 'noise_beta': missing: noise_type 'colored' needs noise_beta"),
        ("noise_type: 'pink'\n  noise_std: 0.5\n  noise_beta: 1.0", "give noise_type 'colored' (pink noise is beta 1)"),
        ("noise_type: 'normal'\n  noise_std: 0.5\n  noise_beta: 1.0", "is the colored noise's exponent"),
        ("noise_type: 'pink'\n  noise_std: 0.5\n  noise_horizon: 0", "noise_horizon must be at least 1, got 0"),
        ("noise_type: 'normal'\n  noise_std: 0.5\n  noise_horizon: 10", "is the colored noise's sequence length"),
        ("noise_type: 'pink'\n  noise_std: 0.5\n  noise_theta: 0.2", "is the Ornstein-Uhlenbeck noise's theta"),
    ],
)
def test_bad_colored_noise_keys_exit_2_with_the_constructors_message(tmp_path, capsys, lines, message):
    path = tmp_path / "bad.yml"
    path.write_text(f"Pendulum-v1:\n  n_timesteps: 300\n  policy: 'MlpPolicy'\n  {lines}\n")
    assert main(["train", "--env", "Pendulum-v1", "--hyperparams", str(path), "--log-folder", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_the_horizon_is_the_envs_episode_length_unless_the_entry_gives_it():
    config = parse_entry({"n_timesteps": 10, "policy": "MlpPolicy", "noise_type": "pink", "noise_std": 0.1},
                         "MountainCarContinuous-v0")  # fmt: skip
    env = make_env(config)
    assert episode_horizon(env) == 999 and make_model(config, env, seed=0).action_noise.horizon == 999
    assert config.make_action_noise(env.action_space).horizon == 999  # the registry's, without an env
    shorter = config.with_overrides({"env_kwargs": {"max_episode_steps": 50}})
    assert make_model(shorter, make_env(shorter), seed=0).action_noise.horizon == 50
    given = config.with_overrides({"noise_horizon": 300})
    assert make_model(given, make_env(given), seed=0).action_noise.horizon == 300
    gym.register("NoTimeLimitPendulum-v0", entry_point="gymnasium.envs.classic_control:PendulumEnv")
    try:
        unlimited = parse_entry(dict(config.hyperparams), "NoTimeLimitPendulum-v0")
        with pytest.raises(HyperparamsError, match="has no max_episode_steps: give noise_horizon"):
            make_model(unlimited, make_env(unlimited), seed=0)
        bounded = unlimited.with_overrides({"noise_horizon": 64})
        assert make_model(bounded, make_env(bounded), seed=0).action_noise.horizon == 64
        too_long = unlimited.with_overrides({"env_kwargs": {"max_episode_steps": MAX_HORIZON + 1}})
        with pytest.raises(HyperparamsError, match="episodes last 100001 steps, more than a colored noise sequence"):
            too_long.make_action_noise(env.action_space)
    finally:
        gym.registry.pop("NoTimeLimitPendulum-v0")


def test_td3_with_pink_noise_builds_and_trains(tmp_path):
    """SB3's TD3 (the td3 preset, with pink noise) takes the package's noise through SB3's ActionNoise interface."""
    path = tmp_path / "entry.yml"
    path.write_text(ENTRY.format(steps=150))
    overrides = {"noise_type": "pink", "noise_std": 0.2, "learning_starts": 100, "policy_kwargs": "dict(net_arch=[16])"}
    config = resolve_config("Pendulum-v1", str(path), preset="td3", overrides=overrides)
    run = build_run(config, seed=0, with_eval_env=False)
    try:
        model = run.model
        assert type(model) is TD3 and type(model.action_noise) is PinkNoise and model.action_noise.horizon == 200
        model.learn(150)
        assert model.num_timesteps == 150 and list(model.action_noise.get_state()["steps"]) == [150]  # every step
    finally:
        run.close()


def test_tune_samples_noise_beta_for_colored_noise_only(tmp_path):
    assert "noise_beta" not in default_space() and "colored" not in default_space()["noise_type"].choices
    assert "noise_beta" in default_space(colored=True)
    config = resolve_config("Pendulum-v1")
    path = tmp_path / "space.yml"
    path.write_text("noise_beta: {}\n")
    space = load_space(path, config)
    assert space["noise_type"].choices == ("normal", "ornstein-uhlenbeck", "colored")
    assert (space["noise_beta"].low, space["noise_beta"].high) == (0.0, MAX_BETA)
    dims = [d for d in default_space().dimensions if d.kind != "same"]
    base = {d.name: d.low if d.kind in ("float", "int") else d.choices[0] for d in dims}
    colored = space.suggest(optuna.trial.FixedTrial({**base, "noise_type": "colored", "noise_beta": 1.3}))
    assert colored["noise_beta"] == 1.3
    gaussian = space.suggest(optuna.trial.FixedTrial({**base, "noise_type": "normal"}))
    assert "noise_beta" not in gaussian
    run = build_run(config.with_overrides(space.to_overrides(colored, config.hyperparams)), seed=0,
                    with_eval_env=False)  # fmt: skip
    try:
        assert type(run.model.action_noise) is ColoredNoise and run.model.action_noise.beta == 1.3
        assert run.model.action_noise.horizon == 200
    finally:
        run.close()
    # A colored entry switched to Gaussian noise by a trial loses its beta
    assert space.to_overrides({"noise_type": "normal"}, {"noise_beta": 1.0})["noise_beta"] is None
    # noise_beta needs colored noise among the choices, or the entry's fixed noise_type colored
    path.write_text("noise_beta: {}\nnoise_type: {choices: [normal]}\n")
    with pytest.raises(HyperparamsError, match="add it to noise_type's choices"):
        load_space(path, config)
    path.write_text("noise_beta: {low: 0.5, high: 1.5}\nnoise_type: {fixed: true}\n")
    with pytest.raises(HyperparamsError, match="noise_type is fixed to the entry's 'ornstein-uhlenbeck'"):
        load_space(path, config)
    pink_entry = config.with_overrides({"noise_type": "colored", "noise_beta": 1.0, "noise_theta": None})
    fixed = load_space(path, pink_entry)
    assert fixed["noise_beta"].when is None and fixed.suggest(optuna.trial.FixedTrial({**base, "noise_beta": 0.8}))
    path.write_text("noise_beta: {low: -1.0, high: 1.0}\n")
    with pytest.raises(HyperparamsError, match=r"noise_beta must be in \[0, 2\]"):
        load_space(path, config)


def test_the_zoo_hand_over_refuses_colored_noise_which_the_zoo_cannot_build(tmp_path):
    pytest.importorskip("rl_zoo3")
    from sb3_ddpg_ext import zoo

    zoo.register()
    path = tmp_path / "pink.yml"
    path.write_text(ENTRY.format(steps=300))
    with pytest.raises(HyperparamsError, match="the RL Zoo builds the action noise itself"):
        zoo.check_train_arguments(["--algo", "ddpg_ext", "--env", "Pendulum-v1", "--conf-file", str(path)])


def test_gaussian_and_colored_noise_of_one_noise_std_have_the_same_size():
    gaussian = make_action_noise("normal", 0.4, 1)
    pink = make_action_noise("pink", 0.4, 1, horizon=200)
    assert isinstance(gaussian, GaussianNoise) and noise_std(gaussian) == noise_std(pink) == pytest.approx(0.4)
