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


def test_begin_creates_the_folder_and_a_begin_that_failed_is_not_marked_failed(tmp_path, config, monkeypatch):
    run_life = RunLifecycle(RunFolder(tmp_path / "new" / "run"))
    run_life.begin(config, 4, eval_freq=20)
    info = run_life.folder.read_info()
    assert info["status"] == "running" and info["seed"] == 4 and info["eval_freq"] == 20

    def full(folder, info):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(RunFolder, "write_info", full)
    never_begun = RunLifecycle(RunFolder(tmp_path / "full"))
    with pytest.raises(OSError, match="No space"), never_begun:
        never_begun.begin(config, 0)
    assert not never_begun.folder.run_file.exists()  # a run that never began is not recorded as failed


def test_resume_refuses_another_folders_plan(tmp_path, config):
    from sb3_ddpg_ext.run.resume import ResumePlan, ResumePoint

    plan = ResumePlan(RunFolder(tmp_path / "a"), {}, config, {}, ResumePoint(None))
    with pytest.raises(ValueError, match="resume plan"):
        RunLifecycle(RunFolder(tmp_path / "b")).resume(plan)


def test_the_one_save_writes_vecnormalize_then_the_model_for_any_algorithm(tmp_path, monkeypatch):
    """train's final save and compare's --save-models are one function: vecnormalize.pkl, then model.zip."""
    import sb3_ddpg_ext.run.lifecycle as lifecycle

    written: list[str] = []
    real = lifecycle.atomic_write_bytes
    monkeypatch.setattr(
        lifecycle, "atomic_write_bytes", lambda path, data: (written.append(path.name), real(path, data))
    )
    td3 = parse_entry({**ENTRY, "normalize": True}, "Pendulum-v1", algo="td3")
    folder = RunFolder(tmp_path / "run")
    run_life = RunLifecycle(folder)
    run_life.begin(td3, 0)
    with run_life:
        run_life.build(td3, 0)
        run_life.save_model()
    assert written == ["vecnormalize.pkl", "model.zip"]
