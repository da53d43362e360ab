"""The ``sb3-ddpg-ext train`` command: what it writes, and that the saved model evaluates as reported."""

import glob
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch as th
import yaml
from stable_baselines3 import TD3
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.cli import build_parser, main, next_run_dir
from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS, read_hyperparams
from sb3_ddpg_ext.distributed import available_cores
from sb3_ddpg_ext.run.build import make_env

TINY = """
Pendulum-v1:
  n_timesteps: 300
  policy: 'MlpPolicy'
  learning_starts: 100
  batch_size: 32
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.2
  noise_schedule: 'lin_1_0.1'
  actor_learning_rate: !!float 1e-4
  critic_learning_rate: !!float 1e-3
  critic_weight_decay: !!float 1e-4
  policy_kwargs: "dict(net_arch=[16, 16], activation_fn=nn.Tanh)"
"""

THREADS = re.compile(r"^PyTorch: (\d+) thread\(s\) \((.+)\)$", re.M)
REPORT = re.compile(r"Evaluation over (\d+) episodes: mean return (-?[\d.]+) \+/- ([\d.]+)")


@pytest.fixture
def tiny_file(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yml"
    path.write_text(TINY)
    return path


def run_train(tmp_path: Path, *arguments: str) -> int:
    return main(["train", "--log-folder", str(tmp_path / "logs"), "--n-eval-episodes", "3", *arguments])


def test_train_writes_a_model_that_loads_and_evaluates_as_reported(tmp_path, tiny_file, capsys):
    assert (
        run_train(
            tmp_path, "--env", "Pendulum-v1", "--hyperparams", str(tiny_file), "--seed", "3", "--eval-freq", "150"
        )
        == 0
    )
    out = capsys.readouterr().out
    report = REPORT.search(out)
    assert report, out
    # The threads chosen, and why: one by default
    threads = THREADS.search(out)
    assert threads and threads.group(1) == "1", out
    assert "the default" in threads.group(2) and "--num-threads overrides" in threads.group(2)
    run = tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1"
    for name in ("model.zip", "hyperparams.yml", "run.yml", "progress.csv", "0.monitor.csv"):
        assert (run / name).is_file(), name
    assert glob.glob(str(run / "events.out.tfevents.*")), "no TensorBoard log"
    assert "eval/mean_reward" in (run / "progress.csv").read_text().splitlines()[0]

    info = yaml.safe_load((run / "run.yml").read_text())
    final = info["results"]["final_evaluation"]
    assert info["seed"] == 3 and info["n_timesteps"] == 300 and info["entry"] == "Pendulum-v1"
    assert int(report.group(1)) == final["n_eval_episodes"] == 3
    assert float(report.group(2)) == pytest.approx(final["mean_return"], abs=0.051)

    # The saved hyperparameters are a Zoo-format file our reader takes back
    config = read_hyperparams("Pendulum-v1", run / "hyperparams.yml")
    assert config.hyperparams == yaml.safe_load(TINY)["Pendulum-v1"]

    # DDPG.load reads the model, and evaluating it the same way gives the reported number
    model = DDPG.load(run / "model.zip")
    assert model.critic.optimizer.param_groups[0]["weight_decay"] == pytest.approx(1e-4)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.num_timesteps == 300
    eval_env = make_env(config, n_envs=1, seed=final["eval_seed"], eval_env=True)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=3, deterministic=True)
    assert mean == pytest.approx(final["mean_return"], abs=1e-6)
    assert std == pytest.approx(final["std_return"], abs=1e-6)


def test_eval_freq_and_run_numbering(tmp_path, tiny_file, capsys):
    args = ("--env", "Pendulum-v1", "--hyperparams", str(tiny_file), "--n-timesteps", "200", "--eval-freq", "100")
    assert run_train(tmp_path, *args) == 0
    assert run_train(tmp_path, *args, "--no-progress-bar") == 0
    runs = tmp_path / "logs" / "ddpg_ext"
    assert sorted(p.name for p in runs.iterdir()) == ["Pendulum-v1_1", "Pendulum-v1_2"]
    assert (runs / "Pendulum-v1_2" / "evaluations.npz").is_file()
    assert (runs / "Pendulum-v1_2" / "best_model.zip").is_file()
    assert yaml.safe_load((runs / "Pendulum-v1_2" / "run.yml").read_text())["n_timesteps"] == 200
    assert next_run_dir(runs, "Pendulum-v1").name == "Pendulum-v1_3"


def test_default_entry(tmp_path, capsys):
    path = tmp_path / "default.yml"
    path.write_text("default:\n  n_timesteps: 150\n  policy: 'MlpPolicy'\n  learning_starts: 100\n")
    assert (
        run_train(tmp_path, "--env", "MountainCarContinuous-v0", "--hyperparams", str(path), "--no-progress-bar") == 0
    )
    assert "entry 'default'" in capsys.readouterr().out
    assert (tmp_path / "logs" / "ddpg_ext" / "MountainCarContinuous-v0_1" / "model.zip").is_file()


def test_preset_replaces_the_algorithm_settings(tmp_path, tiny_file, capsys):
    status = run_train(
        tmp_path,
        "--env",
        "Pendulum-v1",
        "--hyperparams",
        str(tiny_file),
        "--preset",
        "td3",
        "--n-timesteps",
        "150",
        "--no-progress-bar",
    )
    assert status == 0
    run = tmp_path / "logs" / "td3" / "Pendulum-v1_1"
    model = TD3.load(run / "model.zip")
    assert model.batch_size == 256 and model.policy_delay == 2
    info = yaml.safe_load((run / "run.yml").read_text())
    assert info["preset"] == "td3" and info["algorithm"] == "stable_baselines3.td3.td3.TD3"
    saved = yaml.safe_load((run / "hyperparams.yml").read_text())["Pendulum-v1"]
    assert saved["n_timesteps"] == 150 and saved["noise_std"] == 0.1


@pytest.mark.parametrize(
    ("text", "env", "message"),
    [
        (
            "Pendulum-v1:\n  n_timesteps: 10\n  policy: 'MlpPolicy'\n  policy_kwargs: \"__import__('os').getcwd()\"\n",
            "Pendulum-v1",
            "entry 'Pendulum-v1', key 'policy_kwargs': calling",
        ),
        (
            "Pendulum-v1:\n  n_timesteps: 10\n  policy: 'MlpPolicy'\n  gama: 0.9\n",
            "Pendulum-v1",
            "key 'gama': unknown key for DDPG (did you mean 'gamma'?)",
        ),
        ("Pendulum-v1:\n  n_timesteps: 10\n  policy: 'MlpPolicy'\n", "Pendulum-v7", "unknown env id 'Pendulum-v7'"),
        *(
            (
                f"Pendulum-v1:\n  n_timesteps: 10\n  policy: 'MlpPolicy'\n  {line}\n",
                "Pendulum-v1",
                message,
            )
            for line, message in (
                ("policy_delay: 0", "key 'policy_delay': policy_delay must be at least 1, got 0"),
                ("policy_delay: true", "key 'policy_delay': policy_delay must be an integer, got True"),
                ("target_policy_noise: -0.2", "key 'target_policy_noise': target_policy_noise must be non-negative"),
                ("target_noise_clip: -1", "key 'target_noise_clip': target_noise_clip must be non-negative"),
                ('policy_kwargs: "dict(n_critics=0)"', "key 'policy_kwargs': n_critics must be at least 1, got 0"),
                ('policy_kwargs: "dict(n_critics=True)"', "key 'policy_kwargs': n_critics must be an integer"),
            )
        ),
    ],
)
def test_errors_are_reported_without_a_traceback(tmp_path, capsys, text, env, message):
    path = tmp_path / "bad.yml"
    path.write_text(text)
    assert run_train(tmp_path, "--env", env, "--hyperparams", str(path)) == 2
    err = capsys.readouterr().err
    assert f"error: {path}" in err and message in err
    assert "Traceback" not in err and sum("error:" in line for line in err.splitlines()) == 1
    assert not (tmp_path / "logs").exists()


@pytest.mark.skipif(available_cores() < 2, reason="needs 2 cores to ask for 2 threads")
def test_num_threads_overrides_the_default_and_says_so(tmp_path, tiny_file, capsys):
    before = th.get_num_threads()
    try:
        assert run_train(tmp_path, "--hyperparams", str(tiny_file), "--n-timesteps", "120", "--num-threads", "2") == 0
        threads = THREADS.search(capsys.readouterr().out)
        assert threads and threads.groups() == ("2", "--num-threads 2")
        assert yaml.safe_load((tmp_path / "logs/ddpg_ext/Pendulum-v1_1/run.yml").read_text())["num_threads"] == 2
    finally:
        th.set_num_threads(before)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("0", "expected a positive integer or -1 (PyTorch's default), got 0"),
        ("-2", "got -2"),
        ("True", "got 'True'"),
        ("1.5", "got '1.5'"),
        ("many", "got 'many'"),
        (str(available_cores() + 1), f"{available_cores() + 1} threads is more than the {available_cores()} core(s)"),
    ],
)
def test_bad_num_threads_exit_2_with_one_line(tmp_path, capsys, value, message):
    with pytest.raises(SystemExit) as raised:
        run_train(tmp_path, "--num-threads", value)
    assert raised.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith("sb3-ddpg-ext train: error: argument --num-threads: ") and message in error
    assert not (tmp_path / "logs").exists()


def test_defaults_of_the_readme_command():
    """``sb3-ddpg-ext train --env Pendulum-v1`` uses the shipped file's Pendulum-v1 entry (run by the slow test)."""
    args = build_parser().parse_args(["train", "--env", "Pendulum-v1"])
    assert args.hyperparams is None and args.preset is None and args.n_timesteps is None
    assert not args.no_progress_bar and args.num_threads is None  # the default: one thread (see test_threads_*)
    config = read_hyperparams(args.env, args.hyperparams)
    assert config.file == str(DEFAULT_HYPERPARAMS) and config.n_timesteps == 20_000
    assert config.entry == "Pendulum-v1"


def test_console_script_and_zoo_subcommand(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "sb3_ddpg_ext.cli", "zoo", "train", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "--conf-file" in result.stdout and "ddpg_ext" in result.stdout


@pytest.mark.slow
@pytest.mark.long
def test_readme_command_reaches_the_tuned_result(tmp_path):
    """The README's command as is (20k steps, ~2-5 minutes on 2 cores): the tuned Pendulum-v1 entry."""
    result = subprocess.run(
        [sys.executable, "-m", "sb3_ddpg_ext.cli", "train", "--env", "Pendulum-v1", "--log-folder", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert result.returncode == 0, result.stderr
    report = REPORT.search(result.stdout)
    assert report and float(report.group(2)) > -300, result.stdout
