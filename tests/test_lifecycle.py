"""The one run lifecycle of train, compare and tune (:class:`sb3_ddpg_ext.run.lifecycle.RunLifecycle`)."""

import pytest

from sb3_ddpg_ext.common.errors import NonFiniteError
from sb3_ddpg_ext.config import parse_entry
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.lifecycle import RunLifecycle

ENTRY = {"n_timesteps": 60, "policy": "MlpPolicy", "learning_starts": 20, "policy_kwargs": "dict(net_arch=[8])"}


@pytest.fixture
def closed(monkeypatch):
    """The runs whose envs were closed."""
    from sb3_ddpg_ext.run.build import BuiltRun

    closed_runs: list = []
    real_close = BuiltRun.close
    monkeypatch.setattr(BuiltRun, "close", lambda self: (closed_runs.append(self), real_close(self))[-1])
    return closed_runs


@pytest.fixture
def config():
    return parse_entry(ENTRY, "Pendulum-v1", file="test entry")


def test_a_run_begins_learns_completes_and_closes(tmp_path, config, closed):
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.begin(config, 3)
    assert folder.status == "running"
    with RunLifecycle(folder) as run_life:
        run = run_life.build(config, 3)
        run_life.learn(config.n_timesteps)
        assert run.model.num_timesteps == 60
        run_life.complete(final_return=-1.5)
    assert folder.status == "completed" and folder.read_info()["results"] == {"final_return": -1.5}
    assert closed == [run]
    assert list(folder.path.glob("*.monitor.csv"))  # the training env's Monitor file is in the folder


def test_an_error_marks_the_run_failed_is_raised_again_and_closes_the_envs(tmp_path, config, closed):
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.begin(config, 0)
    with pytest.raises(KeyboardInterrupt), RunLifecycle(folder) as run_life:
        run = run_life.build(config, 0)
        raise KeyboardInterrupt
    assert folder.status == "failed" and folder.read_info()["error"] == "KeyboardInterrupt: "
    assert closed == [run]


def test_a_non_finite_error_names_the_last_checkpoint(tmp_path, config):
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.begin(config, 0)
    with pytest.raises(NonFiniteError, match="no checkpoint was written"), RunLifecycle(folder) as run_life:
        run_life.build(config, 0)
        raise NonFiniteError("the critic loss", float("nan"), 5, 50)
    assert "the critic loss is nan at update 5" in folder.read_info()["error"]


def test_learn_checks_the_weights_of_any_algorithm(config):
    """SB3's TD3 has no guard of its own: the lifecycle's check stops a run whose weights are not finite."""
    td3 = parse_entry({**ENTRY, "policy_kwargs": "dict(net_arch=[8])"}, "Pendulum-v1", algo="td3")
    with pytest.raises(NonFiniteError, match="the weights of"), RunLifecycle() as run_life:
        run = run_life.build(td3, 0)
        next(run.model.policy.parameters()).data[0] = float("nan")
        run_life.learn(10)


def test_model_before_build_is_an_error():
    with pytest.raises(RuntimeError, match="build"), RunLifecycle() as run_life:
        _ = run_life.model
