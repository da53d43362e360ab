"""
The one run protocol of ``train``, ``compare`` and ``tune`` (:func:`sb3_ddpg_ext.run.protocol.run_protocol`), through
the real commands at tiny budgets: the same stages in the same order, one evaluation schedule (env steps, whatever
``n_envs``), the final save whole or absent on a full disk. A SIGKILL then ``train --resume`` staying bit-identical
through the protocol is ``tests/test_checkpoint.py::test_sigkill_at_a_random_point_then_resume_is_bit_identical``.
"""

import contextlib
import errno
import io
import json
import os
import pickle
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.diagnostics.schedule import EvaluationSchedule, synced_eval_env
from sb3_ddpg_ext.run.lifecycle import RunLifecycle

#: Three training envs and a budget of 300 env steps: evaluations every 100 env steps fall at 102, 201 and 300
VALUES = {
    "n_timesteps": 300,
    "policy": "MlpPolicy",
    "n_envs": 3,
    "learning_starts": 150,
    "batch_size": 16,
    "buffer_size": 1000,
    "normalize": True,
    "noise_type": "normal",
    "noise_std": 0.1,
    "policy_kwargs": "dict(net_arch=[8])",
}
STEPS = [102, 201, 300]
STAGES = ("begin", "resume", "build", "restore", "learn", "save_model", "complete")


def command(*arguments: str) -> tuple[int, str]:
    """:return: the exit status and stderr of ``sb3-ddpg-ext ARGUMENTS``, run in this process"""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        status = main(list(arguments))
    return status, err.getvalue()


@pytest.fixture
def entry(tmp_path) -> Path:
    path = tmp_path / "entry.yml"
    path.write_text(yaml.safe_dump({"Pendulum-v1": VALUES}))
    return path


@pytest.fixture
def stages(monkeypatch) -> list[str]:
    """The stages the protocol goes through, in order (the protocol is the only user of RunLifecycle)."""
    calls: list[str] = []

    class Recorded(RunLifecycle):
        pass

    def recorded(name):
        real = getattr(RunLifecycle, name)

        def stage(self, *args, **kwargs):
            calls.append(name)
            return real(self, *args, **kwargs)

        return stage

    for name in STAGES:
        setattr(Recorded, name, recorded(name))
    monkeypatch.setattr("sb3_ddpg_ext.run.protocol.RunLifecycle", Recorded)
    return calls


def leftovers(folder: Path) -> list[Path]:
    return [path for path in folder.rglob("*") if ".tmp" in path.name]


# ----- the rule
def test_the_schedule_counts_env_steps_whatever_n_envs():
    schedule = EvaluationSchedule(100)
    schedule.start(0)
    assert [step for step in range(3, 301, 3) if schedule.due(step)] == STEPS
    one_env = EvaluationSchedule(100)
    one_env.start(0)
    assert [step for step in range(1, 301) if one_env.due(step)] == [100, 200, 300]
    resumed = EvaluationSchedule(100)
    resumed.start(200)  # a resumed run: the next multiple after its checkpoint, never the step it starts from
    assert [step for step in range(201, 401) if resumed.due(step)] == [300, 400]
    skipping = EvaluationSchedule(100, skip_until=150)  # tune: nothing before learning starts
    skipping.start(0)
    assert [step for step in range(3, 301, 3) if skipping.due(step)] == [201, 300]
    with pytest.raises(ValueError, match="eval_freq"):
        EvaluationSchedule(0)


def test_sync_then_evaluate_reaches_through_a_frame_stack():
    train = VecFrameStack(VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0)), 2)
    evaluation = VecFrameStack(VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=1), training=False), 2)
    train.reset()
    for _ in range(20):
        train.step(np.zeros((1, 1), dtype=np.float32))

    class Model:
        def get_env(self):
            return train

        def get_vec_normalize_env(self):
            return train.venv

    assert synced_eval_env(Model(), evaluation) is evaluation
    np.testing.assert_array_equal(evaluation.venv.obs_rms.mean, train.venv.obs_rms.mean)
    plain = make_vec_env("Pendulum-v1", n_envs=1, seed=1)
    assert synced_eval_env(Model(), plain) is plain  # an evaluation env without VecNormalize is left alone


# ----- the three commands
def test_train_runs_through_the_protocol(tmp_path, entry, stages):
    status, err = command(
        "train", "--env", "Pendulum-v1", "--hyperparams", str(entry), "--eval-freq", "100", "--n-eval-episodes", "1",
        "--log-folder", str(tmp_path / "logs"), "--no-progress-bar", "--diagnostics",
    )  # fmt: skip
    assert status == 0, err
    assert stages == ["begin", "build", "restore", "learn", "save_model", "complete"]
    (run,) = (tmp_path / "logs" / "ddpg_ext").iterdir()
    with np.load(run / "evaluations.npz") as evaluations:
        assert evaluations["timesteps"].tolist() == STEPS  # every 100 env steps over the 3 envs, not 100 // 3 calls
    info = yaml.safe_load((run / "run.yml").read_text())
    assert info["status"] == "completed" and info["results"]["final_evaluation"]["n_eval_episodes"] == 1
    assert (run / "model.zip").is_file() and (run / "vecnormalize.pkl").is_file() and leftovers(run) == []
    header = (run / "progress.csv").read_text().splitlines()[0].split(",")
    assert {"diagnostics/q_mean", "diagnostics/overestimation_bias"} <= set(header)  # --diagnostics, built below


def test_compare_runs_through_the_protocol(tmp_path, entry, stages):
    status, err = command(
        "compare", "--env", "Pendulum-v1", "--presets", "td3", "--hyperparams", str(entry), "--seeds", "1",
        "--n-timesteps", "300", "--eval-freq", "100", "--n-eval-episodes", "1", "--output", str(tmp_path / "out"),
        "--no-progress", "--save-models", "--n-jobs", "1", "--bootstrap-reps", "50",
    )  # fmt: skip
    assert status == 0, err
    assert stages == ["begin", "build", "restore", "learn", "save_model", "complete"]
    run = tmp_path / "out" / "runs" / "td3" / "Pendulum-v1_seed0"
    steps = [evaluation["step"] for evaluation in json.loads((run / "evaluations.json").read_text())]
    assert steps == STEPS  # the same rule as train's (the one at the end is the one at step 300)
    info = yaml.safe_load((run / "run.yml").read_text())
    assert info["status"] == "completed" and info["results"]["n_timesteps"] == 300
    assert (run / "model.zip").is_file() and (run / "vecnormalize.pkl").is_file() and leftovers(run) == []


def test_tune_runs_through_the_protocol(tmp_path, entry, stages):
    space = tmp_path / "space.yml"
    # train_freq 1: a sampled train_freq of k steps with 3 envs runs past 300 to the next multiple of 3k (SB3's
    # learn), which would add a final evaluation there (the unseeded random sampler drew it 2 times in 10)
    space.write_text("net_arch: {choices: [[8]]}\nlearning_starts: {choices: [150]}\ntrain_freq: {choices: [1]}\n")
    status, err = command(
        "tune", "--env", "Pendulum-v1", "--hyperparams", str(entry), "--n-trials", "1", "--n-timesteps", "300",
        "--space", str(space), "--eval-freq", "100", "--n-eval-episodes", "1", "--sampler", "random", "--pruner",
        "none", "--device", "cpu", "--no-progress-bar", "--output", str(tmp_path / "tune"), "--seeds-per-trial", "1",
        "--final-seeds", "0", "--n-jobs", "1", "--study-name", "protocol",
    )  # fmt: skip
    assert status == 0, err
    assert stages == ["begin", "build", "restore", "learn", "complete"]  # no folder: nothing recorded, nothing saved
    storage = f"sqlite:///{tmp_path / 'tune' / 'study.db'}"
    (trial,) = optuna.load_study(study_name="protocol", storage=storage).trials
    assert sorted(trial.intermediate_values) == [201, 300]  # the same rule, those before learning_starts skipped
    assert not list((tmp_path / "tune").rglob("*.monitor.csv"))


# ----- a full disk during the final save
@pytest.mark.parametrize("full", ["vecnormalize.pkl", "model.zip"])
def test_a_full_disk_at_the_rename_of_compares_td3_save_leaves_it_whole_or_absent(tmp_path, entry, monkeypatch, full):
    """The final save's rename fails (ENOSPC as the directory grows): the file is absent, no temporary file is left,
    the other file is whole or absent, and run.yml says failed (test_reliability.py fails the write itself)."""
    import sb3_ddpg_ext.common.files as files

    real_replace = os.replace

    def replace(source, target):
        if Path(target).name == full:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(target))
        return real_replace(source, target)

    monkeypatch.setattr(files.os, "replace", replace)
    status, err = command(
        "compare", "--env", "Pendulum-v1", "--presets", "td3", "--hyperparams", str(entry), "--seeds", "1",
        "--n-timesteps", "300", "--eval-freq", "300", "--n-eval-episodes", "1", "--output", str(tmp_path / "out"),
        "--no-progress", "--save-models", "--n-jobs", "1",
    )  # fmt: skip
    monkeypatch.undo()
    assert status == 1 and "No space left on device" in err and "Traceback" not in err
    run = tmp_path / "out" / "runs" / "td3" / "Pendulum-v1_seed0"
    assert not (run / full).exists() and leftovers(run) == []
    assert not (run / "model.zip").exists()  # written last: never without its vecnormalize.pkl
    if (run / "vecnormalize.pkl").exists():
        with open(run / "vecnormalize.pkl", "rb") as file:
            assert isinstance(pickle.load(file), VecNormalize)  # whole
    info = yaml.safe_load((run / "run.yml").read_text())
    assert info["status"] == "failed" and "No space left on device" in info["error"]


def test_a_resumed_learn_evaluates_at_the_next_multiple_not_at_its_first_step(tmp_path):
    """Every evaluator starts its schedule from the model's step (SB3's counts its own calls from 0)."""
    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.diagnostics import OverestimationCallback
    from sb3_ddpg_ext.run.evaluation import AtomicEvalCallback

    model = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=50, batch_size=16, policy_kwargs={"net_arch": [8]}, seed=0)
    model.learn(250)
    overestimation = OverestimationCallback(make_vec_env("Pendulum-v1", n_envs=1, seed=1), eval_freq=100)
    overestimation.n_eval_episodes = 1
    atomic = AtomicEvalCallback(
        make_vec_env("Pendulum-v1", n_envs=1, seed=2), eval_freq=100, n_eval_episodes=1, log_path=str(tmp_path)
    )
    model.learn(150, callback=[overestimation, atomic], reset_num_timesteps=False)
    assert [evaluation["step"] for evaluation in overestimation.evaluations] == [300, 400]
    with np.load(tmp_path / "evaluations.npz") as evaluations:
        assert evaluations["timesteps"].tolist() == [300, 400]
