"""
The RL Zoo integration (sb3_ddpg_ext.zoo): the Zoo's own train, enjoy and optimisation on ``ddpg_ext``, every entry
of hyperparams/ddpg_ext.yml built (by our reader and by the Zoo), and hostile input stopped before the Zoo sees it.
"""

import argparse
import glob
import inspect
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

rl_zoo3 = pytest.importorskip("rl_zoo3", reason="the Zoo integration needs rl_zoo3 (pip install 'sb3-ddpg-ext[zoo]')")

from rl_zoo3 import hyperparams_opt  # noqa: E402
from rl_zoo3.exp_manager import ExperimentManager  # noqa: E402
from rl_zoo3.utils import ALGOS  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from sb3_ddpg_ext import DDPG, zoo  # noqa: E402
from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS, load_hyperparams_file, missing_env_dependency, parse_entry  # noqa: E402
from sb3_ddpg_ext.noise import GaussianNoise, OUNoise  # noqa: E402
from sb3_ddpg_ext.run.build import make_env, make_model  # noqa: E402
from sb3_ddpg_ext.schedules import LinearSchedule  # noqa: E402

ENTRIES = load_hyperparams_file(DEFAULT_HYPERPARAMS)
# Cheap to step: classic control and Box2D; MuJoCo and Fetch are built only (one env step costs little there too,
# but building the first MuJoCo model dominates anyway).
CHEAP = ("Pendulum-v1", "MountainCarContinuous-v0", "LunarLanderContinuous-v3", "BipedalWalker-v3", "default")
TINY_OVERRIDES = ["learning_starts:100", "policy_kwargs:dict(net_arch=[16])"]


def zoo_train(tmp_path: Path, *extra: str) -> int:
    arguments = ["train", "--algo", "ddpg_ext", "--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "--seed", "1"]
    return zoo.main([*arguments, *extra])


def test_register_adds_ddpg_ext_to_the_zoo_tables():
    zoo.register()
    zoo.register()  # idempotent
    assert ALGOS["ddpg_ext"] is zoo.ZooDDPG and issubclass(zoo.ZooDDPG, DDPG)
    assert hyperparams_opt.HYPERPARAMS_SAMPLER["ddpg_ext"] is zoo.sample_ddpg_ext_params
    assert hyperparams_opt.HYPERPARAMS_CONVERTER["ddpg_ext"] is zoo.convert_ddpg_ext_params


def test_arguments_handed_to_the_zoo():
    # ddpg_ext is the default here and finds our file; a user's own choices come later and win
    assert zoo.zoo_arguments("train", ["--env", "Pendulum-v1"]) == [
        "--num-threads",
        "1",
        "--algo",
        "ddpg_ext",
        "--conf-file",
        str(DEFAULT_HYPERPARAMS),
        "--env",
        "Pendulum-v1",
    ]
    threads = ["--num-threads", "1"]
    conf = ["--algo=ddpg_ext", "-conf", "mine.yml"]
    assert zoo.zoo_arguments("train", conf) == [*threads, *conf]
    assert zoo.zoo_arguments("train", ["--algo", "td3"]) == [*threads, "--algo", "td3"]
    assert zoo.zoo_arguments("enjoy", ["--env", "Pendulum-v1"]) == [
        *threads,
        "--algo",
        "ddpg_ext",
        "--env",
        "Pendulum-v1",
    ]
    assert zoo.zoo_arguments("plot_train", ["-a", "ddpg_ext"]) == ["-a", "ddpg_ext"]


def test_unknown_script(capsys):
    assert zoo.main(["fly"]) == 2
    assert "unknown script 'fly'" in capsys.readouterr().err


def test_zoo_train_enjoy_and_continue(tmp_path, capsys):
    """The Zoo's train writes its usual outputs with our keys applied; its enjoy and --trained-agent load them."""
    status = zoo_train(
        tmp_path,
        "-n",
        "300",
        "--eval-freq",
        "200",
        "--eval-episodes",
        "1",
        "-tb",
        str(tmp_path / "tb"),
        "--save-freq",
        "250",
        "-params",
        *TINY_OVERRIDES,
        "noise_schedule:'lin_1_0.1'",
        "critic_weight_decay:0.001",
        "actor_learning_rate:'lin_3e-4'",
    )
    assert status == 0
    run = tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1"
    for name in ("Pendulum-v1.zip", "best_model.zip", "evaluations.npz", "0.monitor.csv", "rl_model_250_steps.zip"):
        assert (run / name).is_file(), name
    for name in ("config.yml", "args.yml", "command.txt"):
        assert (run / "Pendulum-v1" / name).is_file(), name
    assert glob.glob(str(tmp_path / "tb" / "Pendulum-v1" / "DDPG_1" / "events.out.tfevents.*"))
    # The Zoo's own files (it writes them with Python tags, hence its loader, on files this test just made)
    saved = yaml.load((run / "Pendulum-v1" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert saved["critic_weight_decay"] == 0.001 and saved["noise_schedule"] == "lin_1_0.1"
    args = yaml.load((run / "Pendulum-v1" / "args.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert args["conf_file"] == str(DEFAULT_HYPERPARAMS)

    # Our keys survived the Zoo's processing: the saved model has them (and DDPG.load reads a Zoo model)
    model = DDPG.load(run / "Pendulum-v1.zip")
    assert model.critic.optimizer.param_groups[0]["weight_decay"] == pytest.approx(1e-3)
    assert model.actor_learning_rate == LinearSchedule(3e-4)
    assert model.exploration.schedule == LinearSchedule(1, 0.1)
    entry = load_hyperparams_file(DEFAULT_HYPERPARAMS)["Pendulum-v1"]  # the shipped entry's noise
    ours = {"normal": GaussianNoise, "ornstein-uhlenbeck": OUNoise}[entry["noise_type"]]
    assert isinstance(model.action_noise, ours)  # the Zoo built SB3's; ZooDDPG swapped in ours
    np.testing.assert_allclose(model.action_noise.sigma, [entry["noise_std"]])
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [200]

    capsys.readouterr()
    status = zoo.main(
        [
            "enjoy",
            "--algo",
            "ddpg_ext",
            "--env",
            "Pendulum-v1",
            "-f",
            str(tmp_path / "logs"),
            "--no-render",
            "-n",
            "250",
        ]
    )
    assert status == 0
    out = capsys.readouterr().out
    assert "Loading" in out and "Episode Reward" in out

    status = zoo_train(
        tmp_path,
        "-n",
        "200",
        "--eval-freq",
        "-1",
        "-i",
        str(run / "Pendulum-v1.zip"),
        "-params",
        "noise_schedule:'lin_1_0.5'",
    )
    assert status == 0
    continued = DDPG.load(tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_2" / "Pendulum-v1.zip")
    assert continued.num_timesteps == 200  # the Zoo's learn() restarts the step counter
    assert continued.critic.optimizer.param_groups[0]["weight_decay"] == pytest.approx(1e-3)  # kept from the run
    assert continued.exploration.schedule == LinearSchedule(1, 0.5)


def test_zoo_optimisation_runs_two_trials_and_reloads_one(tmp_path, monkeypatch):
    from sb3_ddpg_ext.config import space

    monkeypatch.setattr(space, "DEFAULT_NET_ARCHS", ([16], [32]))  # keep the sampled networks tiny
    storage = str(tmp_path / "study.log")
    status = zoo_train(
        tmp_path,
        "-optimize",
        "--n-trials",
        "2",
        "-n",
        "300",
        "--n-evaluations",
        "1",
        "--eval-episodes",
        "1",
        "--sampler",
        "random",
        "--pruner",
        "none",
        "--no-optim-plots",
        "--storage",
        storage,
        "--study-name",
        "ddpg_ext_test",
        "-params",
        "learning_starts:250",
    )
    assert status == 0
    reports = glob.glob(str(tmp_path / "logs" / "ddpg_ext" / "report_Pendulum-v1_2-trials-300-random-none_*.csv"))
    assert len(reports) == 1
    trials = pd.read_csv(reports[0])
    assert len(trials) == 2 and set(trials["state"]) == {"COMPLETE"}
    assert {"params_actor_learning_rate", "params_critic_learning_rate", "params_critic_weight_decay"} <= set(
        trials.columns
    )

    # The Zoo reloads a trial's parameters through our converter
    status = zoo_train(
        tmp_path,
        "-n",
        "150",
        "--eval-freq",
        "-1",
        "--storage",
        storage,
        "--study-name",
        "ddpg_ext_test",
        "--trial-id",
        "1",
    )
    assert status == 0
    runs = sorted(glob.glob(str(tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_*" / "Pendulum-v1.zip")))
    model = DDPG.load(runs[-1])
    trial_params = trials.iloc[1]
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(trial_params["params_critic_learning_rate"])
    assert model.batch_size == int(trial_params["params_batch_size"])


def test_converter_output_is_a_valid_entry():
    params = {
        "gamma": 0.99,
        "batch_size": 128,
        "actor_learning_rate": 1e-4,
        "critic_learning_rate": 1e-3,
        "critic_weight_decay": 1e-2,
        "train_freq": 2,
        "tau": 0.01,
        "noise_type": "ornstein-uhlenbeck",
        "noise_std": 0.3,
        "noise_schedule": "linear",
        "noise_floor": 0.1,
        "net_arch": "400x300",
    }
    hyperparams = zoo.convert_ddpg_ext_params(params)
    assert hyperparams["gamma"] == pytest.approx(0.99) and hyperparams["batch_size"] == 128
    assert hyperparams["gradient_steps"] == 2 and hyperparams["noise_schedule"] == "lin_1_0.1"
    assert hyperparams["policy_kwargs"] == {"net_arch": [400, 300]}
    config = parse_entry({"n_timesteps": 10, "policy": "MlpPolicy", **hyperparams}, "Pendulum-v1")
    assert config.noise_type == "ornstein-uhlenbeck"
    constant = zoo.convert_ddpg_ext_params({**params, "noise_schedule": "constant"})
    assert constant["noise_schedule"] is None
    # A stored parameter that is not of the space (a study's database is input like any file) is refused
    with pytest.raises(ValueError, match=r"key 'policy_kwargs'.*not a parameter of the search space"):
        zoo.convert_ddpg_ext_params({**params, "policy_kwargs": "__import__('os').system('true')"})
    with pytest.raises(ValueError, match=r"key 'net_arch'"):
        zoo.convert_ddpg_ext_params({**params, "net_arch": "__import__('os')"})


def test_zoo_ddpg_reads_what_the_zoo_passes_on(tmp_path):
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

    noise = OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.3 * np.ones(1), theta=0.2)
    model = zoo.ZooDDPG(
        "MlpPolicy",
        "Pendulum-v1",
        action_noise=noise,
        critic_learning_rate="lin_1e-3",
        noise_schedule="cos_1_0.2",
        policy_kwargs={"net_arch": [8]},
        seed=0,
    )
    assert isinstance(model.action_noise, OUNoise) and model.action_noise._theta == pytest.approx(0.2)
    assert model.critic_learning_rate == LinearSchedule(1e-3)
    with pytest.raises(ValueError, match=r"key 'noise_schedule'.*unknown schedule"):
        zoo.ZooDDPG("MlpPolicy", "Pendulum-v1", noise_schedule="sin_1", action_noise=noise)


# --- hostile input stops before the Zoo evaluates anything ------------------------------------------------------------


def test_hostile_conf_file_is_rejected_before_the_zoo_runs(tmp_path, capsys, monkeypatch):
    sentinel = tmp_path / "executed"
    calls = []
    monkeypatch.setattr(os, "system", lambda *args: calls.append(args))
    conf = tmp_path / "evil.yml"
    conf.write_text(
        "Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n"
        f"  policy_kwargs: \"dict(net_arch=[__import__('os').system('touch {sentinel}')])\"\n"
    )
    assert zoo_train(tmp_path, "--conf-file", str(conf), "-n", "50") == 2
    err = capsys.readouterr().err
    assert f"{conf}, entry 'Pendulum-v1', key 'policy_kwargs'" in err
    assert not sentinel.exists() and calls == []
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("-params", "policy_kwargs:__import__('os').system('touch {sentinel}')"),
        ("-params", "learning_rate:(lambda p: p)"),
        ("--env-kwargs", "g:__import__('os').system('touch {sentinel}')"),
    ],
)
def test_hostile_command_line_values_are_rejected(tmp_path, capsys, option, value, monkeypatch):
    sentinel = tmp_path / "executed"
    calls = []
    monkeypatch.setattr(os, "system", lambda *args: calls.append(args))
    assert zoo_train(tmp_path, "-n", "50", option, value.format(sentinel=sentinel)) == 2
    assert f"command line {'--hyperparams' if option == '-params' else option}" in capsys.readouterr().err
    assert not sentinel.exists() and calls == []


def test_plot_train_reads_our_runs(tmp_path, capsys, monkeypatch):
    try:
        zoo.handover._script("plot_train")
    except ImportError as error:
        pytest.skip(f"the Zoo's plots need its 'plots' extra: {error}")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    assert zoo_train(tmp_path, "-n", "400", "--eval-freq", "-1", "-params", *TINY_OVERRIDES) == 0
    status = zoo.main(["plot_train", "-a", "ddpg_ext", "-e", "Pendulum-v1", "-f", str(tmp_path / "logs"), "-w", "1"])
    assert status == 0


# --- every entry of the shipped file builds a model ------------------------------------------------------------------


def _env_for(entry: str) -> str:
    return "Pendulum-v1" if entry == "default" else entry


@pytest.mark.parametrize("entry", list(ENTRIES))
def test_every_entry_builds(entry, tmp_path):
    env_id = _env_for(entry)
    missing = missing_env_dependency(env_id)
    if missing:
        pytest.skip(f"{env_id} needs {missing}, which is not installed")
    hyperparams = dict(ENTRIES[entry])
    if hyperparams.get("replay_buffer_class") == "HerReplayBuffer":
        # SB3's HER buffer builds one info dict per slot up front: 1e6 of them take seconds, and say nothing here
        hyperparams["buffer_size"] = 10_000
    # Our reader
    config = parse_entry(hyperparams, env_id, file=DEFAULT_HYPERPARAMS, entry=entry)
    env = make_env(config, seed=0)
    model = make_model(config, env, seed=0, device="cpu")
    assert isinstance(model, DDPG)
    for key in ("actor_learning_rate", "critic_learning_rate"):
        if key in hyperparams:
            optimizer = model.actor.optimizer if key.startswith("actor") else model.critic.optimizer
            assert optimizer.param_groups[0]["lr"] == pytest.approx(float(hyperparams[key]))
    if entry in CHEAP:
        model.learn(1)
        model.train(gradient_steps=1, batch_size=2)
    env.close()

    # The Zoo's construction of the same entry (what its train does before learning)
    zoo.register()
    conf = tmp_path / "entry.yml"
    # The Zoo reads a ``default`` entry from 2.8 on (rl_zoo3 2.7, our lowest, looks for the env id only)
    zoo_reads_default = '"default"' in inspect.getsource(ExperimentManager.read_hyperparameters)
    conf.write_text(yaml.safe_dump({entry if zoo_reads_default else env_id: hyperparams}))
    manager = ExperimentManager(
        argparse.Namespace(),
        "ddpg_ext",
        env_id,
        str(tmp_path / "logs"),
        eval_freq=-1,
        config=str(conf),
        seed=0,
        verbose=0,
        device="cpu",
    )
    zoo_model, _ = manager.setup_experiment()
    assert isinstance(zoo_model, zoo.ZooDDPG)
    assert type(zoo_model.action_noise) is type(model.action_noise)
    assert (
        zoo_model.critic.optimizer.param_groups[0]["weight_decay"]
        == model.critic.optimizer.param_groups[0]["weight_decay"]
    )
    assert zoo_model.exploration.schedule == model.exploration.schedule
    assert isinstance(zoo_model.get_env(), VecNormalize) == isinstance(model.get_env(), VecNormalize)
    zoo_model.get_env().close()
