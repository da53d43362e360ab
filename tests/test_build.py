"""
Every entry point builds through the one path (:mod:`sb3_ddpg_ext.run.build`): for the same entry and seed, the same
model arguments, the same seeds and the same first actions (random warm-up actions, then noisy policy actions).
"""

import argparse
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback

from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.common.seeding import EVAL_SEED_OFFSET, Seeds
from sb3_ddpg_ext.presets import get_preset
from sb3_ddpg_ext.run import lifecycle
from sb3_ddpg_ext.run.build import build_run, make_env, resolve_config

ENTRY = """
Pendulum-v1:
  n_timesteps: 60
  policy: 'MlpPolicy'
  learning_starts: 30
  batch_size: 16
  buffer_size: 1000
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.3
  noise_schedule: 'lin_1_0.1'
  actor_learning_rate: !!float 1e-4
  critic_weight_decay: !!float 1e-3
  policy_kwargs: "dict(net_arch=[16, 16], critic_action_layer=1)"
"""
SEED = 5
STEPS = 60


class RecordActions(BaseCallback):
    """Keeps the actions the model sends to the env (warm-up and noisy policy actions alike)."""

    def __init__(self) -> None:
        super().__init__()
        self.actions: list[np.ndarray] = []

    def _on_step(self) -> bool:
        self.actions.append(np.array(self.locals["actions"], copy=True))
        return True


@pytest.fixture
def entry_file(tmp_path: Path) -> Path:
    path = tmp_path / "entry.yml"
    path.write_text(ENTRY)
    return path


def reference_actions(config, steps: int = STEPS, seed: int = SEED) -> np.ndarray:
    run = build_run(config, seed=seed)
    recorder = RecordActions()
    run.model.learn(steps, callback=recorder)
    run.close()
    return np.stack(recorder.actions)


def test_seeding_rule():
    seeds = Seeds(3)
    assert (seeds.model, seeds.train_env, seeds.eval_env) == (3, 3, 3 + EVAL_SEED_OFFSET)


def test_cli_train_builds_through_the_one_path(tmp_path, entry_file, monkeypatch):
    built, recorder = [], RecordActions()
    real_build_run = lifecycle.build_run

    def spy(*args, **kwargs):
        run = real_build_run(*args, **kwargs)
        run.callbacks.append(recorder)
        built.append(run)
        return run

    monkeypatch.setattr(lifecycle, "build_run", spy)
    arguments = ["train", "--hyperparams", str(entry_file), "--seed", str(SEED), "--log-folder", str(tmp_path)]
    assert main([*arguments, "--n-eval-episodes", "1", "--no-progress-bar"]) == 0
    config = resolve_config("Pendulum-v1", entry_file)
    (run,) = built
    assert run.config.model_kwargs == config.model_kwargs
    assert run.seeds == Seeds(SEED)
    np.testing.assert_array_equal(np.stack(recorder.actions), reference_actions(config))


def test_presets_build_through_the_one_path(entry_file):
    """``get_preset`` and a preset applied to an entry give the same arguments, noise seed and first actions."""
    config = resolve_config("Pendulum-v1", entry_file, preset="td3", overrides={"learning_starts": 30})
    env = make_env(config, seed=SEED)
    algo_class, kwargs = get_preset("td3", env.action_space, seed=SEED)
    kwargs["learning_starts"] = 30
    assert algo_class is TD3 is config.algo_class
    expected = {key: value for key, value in config.model_kwargs.items()}
    assert {key: value for key, value in kwargs.items() if key != "action_noise"} == expected
    model = algo_class(env=env, seed=SEED, **kwargs)
    recorder = RecordActions()
    model.learn(STEPS, callback=recorder)
    np.testing.assert_array_equal(np.stack(recorder.actions), reference_actions(config))


def test_zoo_hand_over_builds_the_same_model(tmp_path, entry_file):
    """The Zoo builds the model itself; with our entry and seed it is the same model, noise and first actions."""
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_ddpg_ext import zoo

    zoo.register()
    manager = ExperimentManager(
        argparse.Namespace(),
        zoo.ALGO_KEY,
        "Pendulum-v1",
        str(tmp_path / "logs"),
        n_timesteps=STEPS,
        eval_freq=-1,
        seed=SEED,
        config=str(entry_file),
        verbose=0,
        device="cpu",
    )
    zoo_model, _ = manager.setup_experiment()
    config = resolve_config("Pendulum-v1", entry_file)
    run = build_run(config, seed=SEED, device="cpu")
    for (name, ours), (_, theirs) in zip(run.model.policy.state_dict().items(), zoo_model.policy.state_dict().items()):
        assert th.equal(ours, theirs), name
    assert run.model.seed == zoo_model.seed == SEED
    assert run.model.exploration.schedule == zoo_model.exploration.schedule
    assert repr(run.model.action_noise) == repr(zoo_model.action_noise)
    recorder = RecordActions()
    zoo_model.learn(STEPS, callback=recorder)
    run.close()
    np.testing.assert_array_equal(np.stack(recorder.actions), reference_actions(config))
