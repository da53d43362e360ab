"""The Zoo hand-over checks everything the Zoo would ``eval`` or import, for every algorithm and every source."""

from pathlib import Path

import pytest

pytest.importorskip("rl_zoo3")
optuna = pytest.importorskip("optuna")

from sb3_ddpg_ext import zoo  # noqa: E402

PAYLOAD = "__import__('pathlib').Path('{sentinel}').touch()"


def run_zoo_train(tmp_path: Path, *arguments: str) -> int:
    return zoo.main(["train", "-f", str(tmp_path / "logs"), "-n", "50", "--eval-freq", "-1", *arguments])


@pytest.mark.parametrize("algo", ["td3", "sac", "ddpg", "ddpg_ext"])
def test_a_hostile_conf_file_is_refused_for_every_algorithm(tmp_path, capsys, algo):
    sentinel = tmp_path / "SENTINEL"
    conf = tmp_path / "evil.yml"
    payload = PAYLOAD.format(sentinel=sentinel)
    conf.write_text(f'Pendulum-v1:\n  n_timesteps: 50\n  policy: "MlpPolicy"\n  policy_kwargs: "{payload}"\n')
    assert run_zoo_train(tmp_path, "--algo", algo, "--env", "Pendulum-v1", "-conf", str(conf)) == 2
    err = capsys.readouterr().err
    assert "key 'policy_kwargs'" in err and "not allowed" in err
    assert not sentinel.exists() and not (tmp_path / "logs").exists()


def test_the_entry_the_zoo_would_pick_is_the_one_checked(tmp_path, capsys):
    """No entry for the env: the Zoo falls back on 'default' (or 'atari' for Atari envs); that one is checked."""
    sentinel = tmp_path / "SENTINEL"
    conf = tmp_path / "evil.yml"
    payload = PAYLOAD.format(sentinel=sentinel)
    conf.write_text(
        "CartPole-v1:\n  n_timesteps: 50\n  policy: 'MlpPolicy'\n"
        f'default:\n  n_timesteps: 50\n  policy: "MlpPolicy"\n  replay_buffer_kwargs: "{payload}"\n'
    )
    assert run_zoo_train(tmp_path, "--algo", "td3", "--env", "Pendulum-v1", "-conf", str(conf)) == 2
    err = capsys.readouterr().err
    assert "entry 'default'" in err and "replay_buffer_kwargs" in err
    assert not sentinel.exists()


def test_the_zoos_own_file_is_checked_too(tmp_path):
    """Without --conf-file the Zoo reads its own file for the algorithm: it passes the same reader."""
    zoo.register()
    zoo.check_train_arguments(["--algo", "td3", "--env", "Pendulum-v1"])
    zoo.check_train_arguments(["--algo", "sac", "--env", "Pendulum-v1"])


def test_a_poisoned_study_is_refused_before_the_zoo_loads_it(tmp_path, capsys):
    sentinel = tmp_path / "SENTINEL"
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.create_study(storage=storage, study_name="poisoned")
    payload = PAYLOAD.format(sentinel=sentinel)
    for _ in range(2):  # the Zoo loads a trial only for a non-zero id
        study.add_trial(
            optuna.trial.create_trial(
                params={"policy_kwargs": payload},
                distributions={"policy_kwargs": optuna.distributions.CategoricalDistribution([payload])},
                value=0.0,
            )
        )
    arguments = ["--env", "Pendulum-v1", "--storage", storage, "--study-name", "poisoned", "--trial-id", "1"]
    assert run_zoo_train(tmp_path, *arguments) == 2
    err = capsys.readouterr().err
    assert "trial 1 of study 'poisoned'" in err and "policy_kwargs" in err
    assert not sentinel.exists() and not (tmp_path / "logs").exists()


def test_an_unknown_algorithm_is_one_line(tmp_path, capsys):
    assert run_zoo_train(tmp_path, "--algo", "nope", "--env", "Pendulum-v1") == 2
    assert "unknown algorithm 'nope'" in capsys.readouterr().err


def test_enjoy_refuses_a_run_folder_whose_yaml_would_run_code(tmp_path, capsys):
    """The Zoo's enjoy reads config.yml with PyYAML's unsafe loader: a Python tag there is refused first."""
    assert run_zoo_train(tmp_path, "--env", "Pendulum-v1", "-params", "policy_kwargs:dict(net_arch=[8])") == 0
    config = tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1" / "Pendulum-v1" / "config.yml"
    assert config.is_file()
    sentinel = tmp_path / "SENTINEL"
    config.write_text(config.read_text() + f"evil: !!python/object/apply:os.system ['touch {sentinel}']\n")
    capsys.readouterr()
    enjoy = ["enjoy", "--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "--no-render", "-n", "10"]
    assert zoo.main(enjoy) == 2
    err = capsys.readouterr().err
    assert "config.yml" in err and "--unsafe-pickle" in err
    assert not sentinel.exists()


def test_trained_agent_refuses_the_pickles_beside_it(tmp_path, capsys):
    """The Zoo's --trained-agent loads replay_buffer.pkl (and vecnormalize.pkl) found beside the agent: refused."""
    assert run_zoo_train(tmp_path, "--env", "Pendulum-v1", "-params", "policy_kwargs:dict(net_arch=[8])") == 0
    agent = tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1" / "Pendulum-v1.zip"
    assert agent.is_file()
    (agent.parent / "replay_buffer.pkl").write_bytes(b"not read")
    capsys.readouterr()
    assert run_zoo_train(tmp_path, "--env", "Pendulum-v1", "-i", str(agent)) == 2
    err = capsys.readouterr().err
    assert "replay_buffer.pkl" in err and "--unsafe-pickle" in err
    assert not (tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_2").exists()
