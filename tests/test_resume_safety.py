"""
``train --resume`` of a run folder that is not as the run left it, through the real entry point: refused with exit
status 2 and one line, the folder (and any other run's) untouched, or resumed saying from where and how exactly.
"""

import json
import shutil
import zipfile
from pathlib import Path

import pytest
import yaml
from test_reliability import assert_refused, entry, sb3_ddpg_ext

from sb3_ddpg_ext.run.folder import RunFolder


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """Every file and link under ``root``: size and modification time."""
    return {
        str(path.relative_to(root)): (path.lstat().st_size, path.lstat().st_mtime_ns)
        for path in sorted(root.rglob("*"))
        if path.is_file() or path.is_symlink()
    }


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A run with checkpoints at steps 100 and 200, as a killed run leaves it (status running)."""
    tmp = tmp_path_factory.mktemp("trained")
    result = sb3_ddpg_ext(
        "train", "--hyperparams", str(entry(tmp, n_timesteps=300, policy_kwargs="dict(net_arch=[16])")),
        "--log-folder", str(tmp / "logs"), "--no-progress-bar", "--n-eval-episodes", "1", "--save-freq", "100",
        cwd=tmp,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    (run,) = (tmp / "logs" / "ddpg_ext").iterdir()
    folder = RunFolder(run)
    folder.update_info(status="running")
    assert sorted(p.name for p in folder.checkpoint_dir.iterdir()) == ["latest", "step_100", "step_200"]
    return run


@pytest.fixture
def run(trained, tmp_path) -> RunFolder:
    copy = tmp_path / "run"
    shutil.copytree(trained, copy, symlinks=True)
    return RunFolder(copy)


def resume(folder: RunFolder, *options: str):
    return sb3_ddpg_ext("train", "--resume", str(folder.path), "--no-progress-bar", *options, cwd=folder.path.parent)


def refused(folder: RunFolder, *fragments: str, options: tuple[str, ...] = ()) -> None:
    before = snapshot(folder.path)
    assert_refused(resume(folder, *options), *fragments)
    assert snapshot(folder.path) == before


def test_a_pointer_to_a_missing_checkpoint_is_refused(run):
    (run.checkpoint_dir / "latest").write_text("step_900\n")
    refused(run, "names step_900, which is missing or incomplete", "newest complete checkpoint is step_200")


def test_a_deleted_newest_checkpoint_is_refused_and_the_older_one_kept(run):
    shutil.rmtree(run.checkpoint_dir / "step_200")
    refused(run, "names step_200, which is missing or incomplete", "step_100")
    assert (run.checkpoint_dir / "step_100" / "model.zip").is_file()


def test_no_pointer_with_checkpoints_and_a_recorded_checkpoint_that_is_gone(run):
    (run.checkpoint_dir / "latest").unlink()
    refused(run, "no latest pointer", "step_200")
    shutil.rmtree(run.checkpoint_dir)
    refused(run, "run.yml records the checkpoint", "checkpoints/ is gone")


def test_paths_into_another_run_are_refused(run, tmp_path, trained):
    other = RunFolder(tmp_path / "other")
    shutil.copytree(trained, other.path, symlinks=True)
    others = snapshot(other.path)
    (run.checkpoint_dir / "latest").write_text("../../other/checkpoints/step_200\n")
    refused(run, "not a checkpoint of this run")
    # A symlinked checkpoint folder (a resume would prune the other run's checkpoints)
    shutil.rmtree(run.checkpoint_dir)
    run.checkpoint_dir.symlink_to(other.checkpoint_dir)
    refused(run, "is a symbolic link")
    # A symlinked checkpoint inside the run's own folder
    run.checkpoint_dir.unlink()
    run.checkpoint_dir.mkdir()
    (run.checkpoint_dir / "step_200").symlink_to(other.checkpoint_dir / "step_200")
    (run.checkpoint_dir / "latest").write_text("step_200\n")
    refused(run, "is a symbolic link")
    assert snapshot(other.path) == others


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        (("--seed", "5"), "--seed 5 differs from the run's seed 0"),
        (("--n-timesteps", "999"), "--n-timesteps 999 differs from the run's n_timesteps 300"),
        (("--env", "MountainCarContinuous-v0"), "--env MountainCarContinuous-v0 differs from the run's env_id"),
        (("--preset", "td3"), "--preset td3 differs from the run's preset None"),
        (("--hyperparams", "x.yml"), "--hyperparams cannot be given with --resume"),
        (("--save-freq", "7"), "--save-freq 7 differs"),
        (("--checkpoint-without-buffer",), "--checkpoint-without-buffer differs"),
    ],
)
def test_options_that_differ_from_the_run_are_refused(run, options, fragment):
    refused(run, fragment, options=options)


def test_an_unreadable_checkpoint_is_refused_with_exit_2(run):
    model = run.checkpoint_dir / "step_200" / "model.zip"
    model.write_bytes(model.read_bytes()[:100])
    refused(run, "the checkpoint cannot be read", "model.zip")
    (run.checkpoint_dir / "step_200" / "rng.pt").unlink()
    refused(run, "rng.pt is missing")


def without_manifest(model: Path) -> None:
    with zipfile.ZipFile(model) as archive:
        members = {name: archive.read(name) for name in archive.namelist() if not name.startswith("manifest")}
    with zipfile.ZipFile(model, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def test_a_checkpoint_without_a_manifest_needs_unsafe_pickle(run):
    without_manifest(run.checkpoint_dir / "step_200" / "model.zip")
    refused(run, "has no manifest", "--unsafe-pickle")
    result = resume(run, "--unsafe-pickle")
    assert result.returncode == 0, result.stderr
    assert "from checkpoints/step_200 (step 200)" in result.stdout
    assert run.status == "completed"


def test_a_checkpoint_without_its_buffer_resumes_saying_it_is_not_exact(run):
    checkpoint = run.checkpoint_dir / "step_200"
    state = json.loads((checkpoint / "state.json").read_text())
    state.update(replay_buffer=False)  # "exact" left true: the resume must not believe it
    (checkpoint / "state.json").write_text(json.dumps(state))
    (checkpoint / "replay_buffer.pkl").unlink()
    result = resume(run, "--seed", "0")  # the run's own value: accepted
    assert result.returncode == 0, result.stderr
    assert "not exact (the replay buffer was left out)" in result.stdout
    info = run.read_info()
    assert info["status"] == "completed" and info["resumed_not_exact"] == ["the replay buffer was left out"]
    assert info["resumed_from"] == "checkpoints/step_200"


def test_a_changed_hyperparams_file_is_refused(run):
    entries = yaml.safe_load(run.hyperparams_file.read_text())
    entries["Pendulum-v1"]["batch_size"] = 32
    run.hyperparams_file.write_text(yaml.safe_dump(entries))
    refused(run, "hyperparams.yml", "changed since the run started")


def test_a_python_tag_in_run_yml_is_refused(run):
    text = run.run_file.read_text()
    run.run_file.write_text(text + "extra: !!python/object/apply:os.system ['touch pwned']\n")
    refused(run, "run.yml", "not a safe YAML file")
    assert run.status is None  # (unreadable, as it was)
    assert not (run.path.parent / "pwned").exists()


def test_a_resume_is_planned_once_and_its_checkpoint_read_once(run, monkeypatch):
    """The plan (run.resume) reads the checkpoint's model once; the run consumes it, and the plan's reasons print."""
    from sb3_ddpg_ext import DDPG
    from sb3_ddpg_ext.run import resume as resume_module
    from sb3_ddpg_ext.run import training

    checkpoint = run.checkpoint_dir / "step_200"
    state = json.loads((checkpoint / "state.json").read_text())
    state.update(replay_buffer=False, exact=False, not_exact_because=["the train env is reset on resume: a test"])
    (checkpoint / "state.json").write_text(json.dumps(state))
    (checkpoint / "replay_buffer.pkl").unlink()
    plan = resume_module.plan_resume(run.path)
    assert (plan.checkpoint, plan.step, plan.weights_only) == (checkpoint, 200, True)
    assert plan.settings["seed"] == 0 and plan.settings["save_freq"] == 100
    assert plan.not_exact == ["the train env is reset on resume: a test", "the replay buffer was left out"]
    assert isinstance(plan.model, DDPG) and plan.model.num_timesteps == 200

    loads, plans = [], []
    original_load, original_plan = DDPG.load.__func__, resume_module.plan_resume

    def counting_load(cls, path, *args, **kwargs):
        loads.append(Path(path))
        return original_load(cls, path, *args, **kwargs)

    def counting_plan(*args, **kwargs):
        plans.append(args)
        return original_plan(*args, **kwargs)

    monkeypatch.setattr(DDPG, "load", classmethod(counting_load))
    monkeypatch.setattr(resume_module, "plan_resume", counting_plan)
    monkeypatch.setattr(training, "plan_resume", counting_plan)
    monkeypatch.setattr("sb3_ddpg_ext.cli.train.plan_resume", counting_plan)
    result = resume(run)
    assert result.returncode == 0, result.stderr
    assert [path for path in loads if run.checkpoint_dir in path.parents] == [checkpoint / "model.zip"]
    assert len(plans) == 1
    assert (
        "note: the resumed run is not exact (the train env is reset on resume: a test; the replay buffer was left out)"
        in result.stdout
    )
    assert run.read_info()["resumed_not_exact"] == plan.not_exact


# ----- issue 28: the logs cut back whole, one process per run folder, no link followed, a read-only folder


class Killed(BaseException):
    """Stands for a SIGKILL at one point of the resume (nothing after it runs; a BaseException, as a kill is)."""


def logs(folder: RunFolder) -> dict[str, str]:
    return {path.name: path.read_text() for path in sorted(folder.path.glob("*.csv"))}


def test_a_kill_before_the_logs_are_cut_back_loses_no_row(run, monkeypatch):
    """A kill after the resumed run's envs and logger are made and before the kept rows are written again (where
    0.2.0 had already truncated the Monitor file and progress.csv): every row is still there; then a kill in the
    cut-back's own write (before its rename) leaves the Monitor file whole too; a resume afterwards keeps the rows."""
    from sb3_ddpg_ext.persistence import resume_logs

    # SB3 logs a row every 4 episodes: this short run wrote none; rows as a longer run would have them
    (run.path / "progress.csv").write_text("time/total_timesteps,train/n_updates\n100,50\n200,150\n300,250\n")
    before = logs(run)
    monitor_rows = before["0.monitor.csv"].splitlines()[2:]
    assert monitor_rows

    def killed(*args, **kwargs):
        raise Killed

    monkeypatch.setattr(resume_logs.KeptLogs, "restore", killed)
    with pytest.raises(Killed):
        resume(run)
    assert logs(run) == before
    monkeypatch.undo()

    real_write = resume_logs.atomic_write_text

    def killed_in_the_write(path, text):  # the temporary file written, the kill before the rename
        real_write(Path(path).with_name(".kept.tmp"), text)
        raise Killed

    monkeypatch.setattr(resume_logs, "atomic_write_text", killed_in_the_write)
    with pytest.raises(Killed):
        resume(run)
    assert logs(run)["0.monitor.csv"] == before["0.monitor.csv"]
    monkeypatch.undo()

    result = resume(run)
    assert result.returncode == 0, result.stderr
    after = logs(run)
    assert after["0.monitor.csv"].splitlines()[:2] == before["0.monitor.csv"].splitlines()[:2]  # the run's header
    assert [row.split(",")[:2] for row in after["0.monitor.csv"].splitlines()[2:]][: len(monitor_rows)] == [
        row.split(",")[:2] for row in monitor_rows
    ]  # the kept episodes, then the resumed run's
    assert after["progress.csv"].splitlines()[:3] == ["time/total_timesteps,train/n_updates", "100,50", "200,150"]
    assert not (run.path / resume_logs.PROGRESS_TMP).exists()


HOLD = """
import sys, time
from sb3_ddpg_ext.run.folder import RunFolder
with RunFolder(sys.argv[1]).lock():
    print("held", flush=True)
    time.sleep(120)
"""


def test_a_second_process_on_a_run_folder_is_refused_until_the_first_ends(run, tmp_path):
    """Two processes on one run folder: the second resume (or a run into it) is refused with the holder's pid,
    nothing changed; the lock dies with its holder (SIGKILL), and the resume then runs."""
    import signal
    import subprocess
    import sys

    from sb3_ddpg_ext.run.build import resolve_config
    from sb3_ddpg_ext.run.folder import RunFolderError
    from sb3_ddpg_ext.run.training import train_and_save

    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(run.path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        before = snapshot(run.path)
        refused(run, f"the run folder is in use by another process (pid {holder.pid})")
        assert snapshot(run.path) == before
        shared = tmp_path / "shared"  # a fresh run folder two runs were given
        shared.mkdir()
        other = subprocess.Popen([sys.executable, "-c", HOLD, str(shared)], stdout=subprocess.PIPE, text=True)
        try:
            assert other.stdout is not None and other.stdout.readline().strip() == "held"
            config = resolve_config("Pendulum-v1", run.hyperparams_file)
            with pytest.raises(RunFolderError, match=f"in use by another process \\(pid {other.pid}\\)"):
                train_and_save(config, shared, progress_bar=False)
            assert sorted(path.name for path in shared.iterdir()) == [".lock"]  # the holder's, nothing else
        finally:
            other.kill()
            other.wait()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert (run.path / ".lock").exists()  # left by the killed holder, its lock gone with it
    result = resume(run)
    assert result.returncode == 0, result.stderr
    assert run.status == "completed" and not (run.path / ".lock").exists()


@pytest.mark.parametrize("name", ["run.yml", "hyperparams.yml", "0.monitor.csv", "progress.csv"])
def test_a_file_of_the_run_that_is_a_link_out_of_the_folder_is_refused(run, tmp_path, name):
    outside = tmp_path / "outside"
    outside.mkdir()
    target = outside / name
    shutil.move(run.path / name, target)
    (run.path / name).symlink_to(target)
    content = target.read_bytes()
    refused(run, f"the run's file {run.path / name} is a symbolic link: refused")
    assert target.read_bytes() == content


def test_a_read_only_run_folder_is_refused_before_anything_starts(run, monkeypatch):
    """Simulated (root passes the permission bits): os.access says the folder cannot be written."""
    import os

    real_access = os.access
    monkeypatch.setattr(
        os, "access", lambda path, mode, **kw: False if Path(path) == run.path else real_access(path, mode, **kw)
    )
    refused(run, f"{run.path} is not writable")
    assert run.status == "running"


def test_a_run_folder_on_a_read_only_mount_is_refused(run, tmp_path):
    """For real: the run folder on a tmpfs remounted read-only (needs root and mount; skipped elsewhere)."""
    import subprocess

    mount = tmp_path / "mount"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512m", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root and CAP_SYS_ADMIN)")
    try:
        shutil.copytree(run.path, mount / "run", symlinks=True)
        assert subprocess.run(["mount", "-o", "remount,ro", str(mount)], capture_output=True).returncode == 0
        folder = RunFolder(mount / "run")
        refused(folder, f"{folder.path} is not writable")
        assert folder.status == "running"
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)
