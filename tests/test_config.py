"""The safe reader of Zoo-format YAML files and the safe parser of Python-literal strings (sb3_ddpg_ext.config)."""

import os
import re
from pathlib import Path

import pytest
import torch as th
import yaml
from stable_baselines3 import HerReplayBuffer
from torch import nn

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.config import (
    DEFAULT_HYPERPARAMS,
    HyperparamsError,
    check_file,
    load_hyperparams_file,
    parse_entry,
    read_hyperparams,
    safe_eval,
)
from sb3_ddpg_ext.noise import GaussianNoise, OUNoise
from sb3_ddpg_ext.run.build import make_env, make_model
from sb3_ddpg_ext.schedules import LinearSchedule

REPO = Path(__file__).resolve().parents[1]
TINY = {"n_timesteps": 100, "policy": "MlpPolicy"}


def write_yaml(tmp_path: Path, text: str, name: str = "hp.yml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- the safe parser -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("dict(net_arch=[400, 300], activation_fn=nn.ReLU)", {"net_arch": [400, 300], "activation_fn": nn.ReLU}),
        ("dict(net_arch=dict(pi=[64], qf=[400, 300]))", {"net_arch": {"pi": [64], "qf": [400, 300]}}),
        (
            "dict(activation_fn=th.nn.Tanh, optimizer_class=th.optim.AdamW)",
            {"activation_fn": nn.Tanh, "optimizer_class": th.optim.AdamW},
        ),
        ("dict(activation_fn=torch.nn.ELU)", {"activation_fn": nn.ELU}),
        ("dict(info_keywords=('is_success',))", {"info_keywords": ("is_success",)}),
        (
            "dict(norm_obs=True, norm_reward=False, clip_obs=-1.5e1)",
            {"norm_obs": True, "norm_reward": False, "clip_obs": -15.0},
        ),
        ("{'a': None, 1: [1, 2.5, 'x']}", {"a": None, 1: [1, 2.5, "x"]}),
        ("HerReplayBuffer", HerReplayBuffer),
        ("linear_schedule(0.001)", LinearSchedule(0.001)),
        ("LinearSchedule(1, 0.1)", LinearSchedule(1, 0.1)),
        ("  [ ]  ", []),
    ],
)
def test_safe_eval_reads_zoo_strings(text, expected):
    assert safe_eval(text) == expected


SENTINEL_COMMAND = "touch {sentinel}"

HOSTILE = {
    "import call": "__import__('os').system('{cmd}')",
    "nested in dict": "dict(net_arch=[64], activation_fn=__import__('os').system('{cmd}'))",
    "attribute access": "os.system('{cmd}')",
    "attribute on allowed name": "nn.ReLU.__init__.__globals__",
    "dunder walk": "().__class__.__bases__[0].__subclasses__()",
    "lambda": "lambda: __import__('os').system('{cmd}')",
    "lambda in dict": "dict(activation_fn=lambda x: x)",
    "unknown name": "dict(activation_fn=Swish)",
    "builtin call": "open('/etc/passwd')",
    "eval": "eval(\"__import__('os').system('{cmd}')\")",
    "exec": "exec('import os')",
    "getattr": "getattr(nn, 'ReLU')",
    "globals": "globals()",
    "comprehension": "[__import__('os').system('{cmd}') for _ in [1]]",
    "operator": "2 ** 100000000",
    "string repetition": "'x' * 10**9",
    "subscript": "[1][0]",
    "f-string": "f\"{{__import__('os').system('{cmd}')}}\"",
    "conditional": "nn.ReLU if True else nn.Tanh",
    "walrus": "(x := 1)",
    "star kwargs": "dict(**{{'a': 1}})",
    "positional dict": "dict([('a', 1)])",
    "schedule with name": "linear_schedule(nn.ReLU)",
    "call on allowed class": "nn.ReLU()",
    "deep nesting": "[" * 100 + "]" * 100,
    "not an expression": "import os",
    "statement": "x = 1",
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_safe_eval_rejects_and_runs_nothing(name, tmp_path, monkeypatch):
    sentinel = tmp_path / "executed"
    calls = []
    monkeypatch.setattr(os, "system", lambda *args: calls.append(args))
    text = HOSTILE[name].format(cmd=SENTINEL_COMMAND.format(sentinel=sentinel))
    with pytest.raises(ValueError, match=r"not allowed|unknown name|not a valid expression|nested deeper|only"):
        safe_eval(text)
    assert not sentinel.exists()
    assert calls == []


def test_safe_eval_messages_name_the_problem():
    with pytest.raises(ValueError, match=r"attribute access 'os\.system' is not allowed"):
        safe_eval("os.system")
    with pytest.raises(ValueError, match=r"calling \"__import__\('os'\)\.system\" is not allowed"):
        safe_eval("__import__('os').system('ls')")
    with pytest.raises(ValueError, match=r"unknown name 'Relu'.*did you mean"):
        safe_eval("Relu")
    with pytest.raises(ValueError, match="lambda expressions are not allowed"):
        safe_eval("lambda: 0")


# --- hostile and malformed files --------------------------------------------------------------------------------------


def test_hostile_yaml_string_is_rejected_naming_file_entry_key(tmp_path, monkeypatch):
    sentinel = tmp_path / "executed"
    calls = []
    monkeypatch.setattr(os, "system", lambda *args: calls.append(args))
    path = write_yaml(
        tmp_path,
        f"""
Pendulum-v1:
  n_timesteps: 100
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[64], activation_fn=__import__('os').system('touch {sentinel}'))"
""",
    )
    with pytest.raises(HyperparamsError) as info:
        read_hyperparams("Pendulum-v1", path)
    error = info.value
    assert (error.file, error.entry, error.key) == (str(path), "Pendulum-v1", "policy_kwargs")
    assert str(error).startswith(f"{path}, entry 'Pendulum-v1', key 'policy_kwargs': calling")
    assert not sentinel.exists() and calls == []


@pytest.mark.parametrize(
    "tagged",
    [
        "!!python/object/apply:os.system ['touch {sentinel}']",
        "!!python/name:os.system",
        "!!python/object/new:subprocess.Popen [['touch', '{sentinel}']]",
    ],
)
def test_python_yaml_tags_are_rejected(tagged, tmp_path):
    sentinel = tmp_path / "executed"
    path = write_yaml(
        tmp_path,
        f"Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n  gamma: {tagged.format(sentinel=sentinel)}\n",
    )
    with pytest.raises(HyperparamsError, match=r"not a safe YAML file.*Python objects are not allowed"):
        read_hyperparams("Pendulum-v1", path)
    assert not sentinel.exists()


def test_python_files_are_not_read(tmp_path):
    path = write_yaml(tmp_path, "import os\nos.system('true')\nhyperparams = {}\n", name="hp.py")
    with pytest.raises(HyperparamsError, match="must be YAML"):
        load_hyperparams_file(path)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("learning_rat", "!!float 1e-3", "unknown key for DDPG.*did you mean 'learning_rate'"),
        ("batch_size", "'256'", r"batch_size must be an integer, got '256' \(YAML reads '256' as a string"),
        ("batch_size", "0", "must be at least 1"),
        ("gamma", "1.5", r"gamma must be in \[0, 1\], got 1.5"),
        ("tau", "0", r"tau must be in \(0, 1\], got 0"),
        ("tau", "true", r"tau must be a number \(in \(0, 1\]\), got True"),
        ("learning_rate", "1e-3", "YAML reads '1e-3' as a string"),
        ("learning_rate", "'exp_1e-3_1e-5'", "expected a number or 'lin_<value>'"),
        ("learning_rate", "'lambda p: p'", "expected a number or 'lin_<value>'"),
        ("actor_learning_rate", "'lin_fast'", "bad schedule 'lin_fast'"),
        ("noise_schedule", "'sin_1'", "unknown schedule 'sin_1'"),
        ("train_freq", "[1, 'epoch']", r"\[n, 'step' \| 'episode'\]"),
        (
            "noise_type",
            "'gauss'",
            "noise_type must be one of 'normal', 'ornstein-uhlenbeck', 'colored', 'pink', got 'gauss'",
        ),
        ("noise_std", "0.1", "given without noise_type"),
        ("policy", "'LstmPolicy'", "expected one of \\['CnnPolicy', 'MlpPolicy', 'MultiInputPolicy'\\]"),
        ("policy", "'os.path.join'", "not under an allowed package"),
        ("policy_kwargs", "'dict(net_arch=\"big\")'", "net_arch must be a list of positive layer sizes"),
        ("policy_kwargs", "'dict(n_critic=2)'", "unknown argument 'n_critic'.*did you mean 'n_critics'"),
        ("policy_kwargs", "'dict(activation_fn=nn.functional.relu)'", "attribute access 'nn.functional.relu'"),
        ("policy_kwargs", "'[64, 64]'", "expected a mapping"),
        ("policy_kwargs", "{activation_fn: 'nn.ReLU'}", "expected an activation class.*strings inside a YAML mapping"),
        ("normalize", "'dict(norm_ob=True)'", "unknown argument 'norm_ob'"),
        ("replay_buffer_class", "'os.system'", "attribute access 'os.system'"),
        ("replay_buffer_class", "'nn.ReLU'", "expected a replay buffer class"),
        ("env_wrapper", "'os.system'", "not under an allowed package"),
        ("env_wrapper", "'gymnasium.wrappers.NoSuchWrapper'", "is not a gymnasium wrapper class"),
        ("callback", "'stable_baselines3.common.callbacks.EvalCallbak'", "is not an SB3 callback class"),
        ("monitor_kwargs", "'dict(info_keyword=(1,))'", "unknown argument 'info_keyword'"),
        ("critic_loss", "'l1'", "critic_loss must be one of 'mse', 'huber', got 'l1'"),
        ("train_impl", "bogus", "train_impl must be one of 'fast', 'reference', got 'bogus'"),
        ("optimize_memory_usage", "1", "optimize_memory_usage must be True or False, got 1"),
        ("n_envs", "1.5", "n_envs must be an integer, got 1.5"),
        ("max_grad_norm", "-1", "max_grad_norm must be positive, got -1"),
        ("seed", "3", "not allowed in a hyperparameter file: give it on the command line"),
        ("action_noise", "'NormalActionNoise'", "write noise_type"),
        ("n_timesteps", "1e6", "YAML reads '1e6' as a string"),
    ],
)
def test_bad_values_name_file_entry_and_key(tmp_path, key, value, message):
    lines = {"n_timesteps": "100", "policy": "'MlpPolicy'", key: value}
    body = "\n".join(f"  {k}: {v}" for k, v in lines.items())
    path = write_yaml(tmp_path, f"Pendulum-v1:\n{body}\n")
    with pytest.raises(HyperparamsError, match=message) as info:
        read_hyperparams("Pendulum-v1", path)
    assert (info.value.file, info.value.entry, info.value.key) == (str(path), "Pendulum-v1", key)


@pytest.mark.parametrize(
    ("key", "yaml_value", "value"),
    [
        ("tau", "2.0", 2.0),
        ("tau", "true", True),
        ("gamma", "1.5", 1.5),
        ("batch_size", "0", 0),
        ("critic_loss", "'l1'", "l1"),
        ("train_impl", "bogus", "bogus"),
    ],
)
def test_file_and_constructor_share_the_rules_and_messages(tmp_path, key, yaml_value, value):
    """One copy of the checks (sb3_ddpg_ext.common.validation): a file's value fails as the same constructor argument
    does."""
    path = write_yaml(tmp_path, f"Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n  {key}: {yaml_value}\n")
    with pytest.raises(HyperparamsError) as from_file:
        read_hyperparams("Pendulum-v1", path)
    assert (from_file.value.file, from_file.value.entry, from_file.value.key) == (str(path), "Pendulum-v1", key)
    with pytest.raises((TypeError, ValueError)) as from_constructor:
        DDPG("MlpPolicy", "Pendulum-v1", **{key: value})
    assert from_file.value.message == str(from_constructor.value)
    assert str(from_file.value) == f"{path}, entry 'Pendulum-v1', key '{key}': {from_constructor.value}"


def test_integral_floats_are_integers_but_booleans_are_not_numbers():
    config = parse_entry({**TINY, "n_timesteps": 2e4, "batch_size": 256.0, "learning_starts": 0}, "Pendulum-v1")
    assert config.n_timesteps == 20_000 and type(config.n_timesteps) is int
    assert config.model_kwargs["batch_size"] == 256 and type(config.model_kwargs["batch_size"]) is int
    with pytest.raises(HyperparamsError, match=r"batch_size must be an integer, got 256\.5"):
        parse_entry({**TINY, "batch_size": 256.5}, "Pendulum-v1")
    for key in ("batch_size", "gamma", "noise_std", "learning_rate"):
        entry = {**TINY, "noise_type": "normal", "noise_std": 0.1, key: True}
        with pytest.raises(HyperparamsError, match=f"key '{key}'"):
            parse_entry(entry, "Pendulum-v1")


def test_missing_keys(tmp_path):
    path = write_yaml(tmp_path, "Pendulum-v1:\n  policy: 'MlpPolicy'\n")
    with pytest.raises(HyperparamsError, match="key 'n_timesteps': missing"):
        read_hyperparams("Pendulum-v1", path)
    path = write_yaml(tmp_path, "Pendulum-v1:\n  n_timesteps: 10\n  policy: 'MlpPolicy'\n  noise_type: normal\n")
    with pytest.raises(HyperparamsError, match="key 'noise_std': missing"):
        read_hyperparams("Pendulum-v1", path)


def test_unknown_and_missing_env_ids(tmp_path):
    path = write_yaml(tmp_path, "Pendulum-v1:\n  n_timesteps: 10\n  policy: 'MlpPolicy'\n")
    with pytest.raises(HyperparamsError, match=r"unknown env id 'Pendulum-v9'.*did you mean 'Pendulum-v1'") as info:
        read_hyperparams("Pendulum-v9", path)
    assert info.value.file == str(path)
    with pytest.raises(
        HyperparamsError, match="no entry for 'MountainCarContinuous-v0' and no 'default' entry; entries: Pendulum-v1"
    ):
        read_hyperparams("MountainCarContinuous-v0", path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "the file is empty"),
        ("- 1\n- 2\n", "expected a mapping of env ids"),
        ("Pendulum-v1: 3\n", "entry 'Pendulum-v1': expected a mapping of hyperparameters"),
        ("Pendulum-v1:\n  n_timesteps: 1\n  n_timesteps: 2\n", "found duplicate key 'n_timesteps'"),
        ("Pendulum-v1:\n  n_timesteps: 1\nPendulum-v1:\n  n_timesteps: 2\n", "found duplicate key 'Pendulum-v1'"),
        ("Pendulum-v1: [unclosed\n", "not a valid YAML file"),
        (
            "a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
            "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
            "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]\n",
            "expands to more than",
        ),
    ],
)
def test_malformed_files(tmp_path, text, message):
    path = write_yaml(tmp_path, text)
    with pytest.raises(HyperparamsError, match=message) as info:
        load_hyperparams_file(path)
    assert str(path) in str(info.value)


def test_oversized_and_missing_files(tmp_path):
    path = write_yaml(tmp_path, "# " + "x" * (1 << 20) + "\n")
    with pytest.raises(HyperparamsError, match="larger than"):
        load_hyperparams_file(path)
    with pytest.raises(HyperparamsError, match="no such hyperparameter file"):
        load_hyperparams_file(tmp_path / "nope.yml")


# --- reading entries --------------------------------------------------------------------------------------------------


def test_default_file_pendulum_entry():
    config = read_hyperparams("Pendulum-v1")
    assert config.file == str(DEFAULT_HYPERPARAMS) and config.entry == "Pendulum-v1"
    assert config.algo_class is DDPG
    raw = load_hyperparams_file(DEFAULT_HYPERPARAMS)["Pendulum-v1"]  # what the file says, read through the checks
    assert config.n_timesteps == raw["n_timesteps"] == 20_000  # the README's main job: the suite's budget
    assert config.noise_type == raw["noise_type"] and config.noise_std == raw["noise_std"]
    assert config.model_kwargs["actor_learning_rate"] == raw["actor_learning_rate"]
    arch = config.model_kwargs["policy_kwargs"]["net_arch"]
    assert f"net_arch={arch}".replace(" ", "") in raw["policy_kwargs"].replace(" ", "")


def test_every_tuned_entry_of_the_shipped_file_states_its_held_out_check():
    """A ``status: tuned`` entry carries the held-out result and the commands (issue 19), not a search's value."""
    text = DEFAULT_HYPERPARAMS.read_text()
    blocks = text.split("\n\n")
    tuned = [b for b in blocks if "# status: tuned" in b]
    assert tuned, "the shipped file has no tuned entry"
    for block in tuned:
        env = next(line[:-1] for line in block.splitlines() if line.endswith(":") and not line.startswith((" ", "#")))
        assert "Held-out check: retrained on seeds" in block and "mean return" in block, env
        assert "sb3-ddpg-ext tune --env " + env in block and "check_tuned.py --env " + env in block, env


def test_default_entry_is_used_for_other_envs(tmp_path):
    path = write_yaml(
        tmp_path,
        "default:\n  n_timesteps: 10\n  policy: 'MlpPolicy'\nPendulum-v1:\n  n_timesteps: 5\n  policy: 'MlpPolicy'\n",
    )
    config = read_hyperparams("MountainCarContinuous-v0", path)
    assert (config.entry, config.env_id, config.n_timesteps) == ("default", "MountainCarContinuous-v0", 10)


def test_zoo_forms_are_parsed(tmp_path):
    path = write_yaml(
        tmp_path,
        """
Pendulum-v1:
  n_timesteps: !!float 2e4
  policy: 'MlpPolicy'
  n_envs: 2
  learning_rate: lin_1e-3
  actor_learning_rate: 'exp_1e-3_1e-5'
  critic_learning_rate: 0.001
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.3
  noise_schedule: 'lin_1_0.1'
  train_freq: [4, "step"]
  gradient_steps: -1
  normalize: "dict(norm_obs=True, norm_reward=False)"
  gamma: 0.95
  env_wrapper:
    - gymnasium.wrappers.TimeLimit:
        max_episode_steps: 50
  monitor_kwargs: "dict(info_keywords=())"
  policy_kwargs: "dict(net_arch=[16], activation_fn=nn.Tanh, critic_action_layer=1, layer_norm=True)"
""",
    )
    config = read_hyperparams("Pendulum-v1", path)
    assert config.n_timesteps == 20_000 and config.n_envs == 2
    assert config.model_kwargs["learning_rate"] == LinearSchedule(1e-3)
    assert config.model_kwargs["train_freq"] == (4, "step")
    assert config.normalize == {"norm_obs": True, "norm_reward": False, "gamma": 0.95}
    assert config.env_wrappers[0][1] == {"max_episode_steps": 50}
    env = make_env(config, seed=0)
    model = make_model(config, env, seed=0)
    assert isinstance(model.action_noise, OUNoise) and model.action_noise.n_envs == 2
    assert model.exploration.schedule == LinearSchedule(1, 0.1)
    assert model.policy.critic_action_layer == 1 and model.policy.activation_fn is nn.Tanh
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    model.learn(60)
    assert env.get_attr("spec")[0].max_episode_steps == 50


def test_overrides_and_round_trip(tmp_path):
    no_noise = {key: None for key in ("noise_type", "noise_std", "noise_theta", "noise_schedule")}
    config = read_hyperparams("Pendulum-v1", overrides={"n_timesteps": 500, **no_noise})
    assert config.n_timesteps == 500 and config.noise_type is None
    again = write_yaml(tmp_path, config.to_yaml())
    reread = read_hyperparams("Pendulum-v1", again)
    assert reread.hyperparams == config.hyperparams
    assert reread.model_kwargs == config.model_kwargs
    with pytest.raises(HyperparamsError, match="key 'gamma'"):
        config.with_overrides({"gamma": "high"})


def test_model_built_from_entry_uses_the_new_keys():
    entry = {
        **TINY,
        "actor_learning_rate": 1e-4,
        "critic_learning_rate": 3e-3,
        "critic_weight_decay": 1e-2,
        "noise_type": "normal",
        "noise_std": 0.2,
        "policy_kwargs": "dict(net_arch=[16, 16], output_layer_init=3e-3)",
    }
    config = parse_entry(entry, "Pendulum-v1")
    model = make_model(config, make_env(config, seed=0), seed=0)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(3e-3)
    assert model.critic.optimizer.param_groups[0]["weight_decay"] == pytest.approx(1e-2)
    assert isinstance(model.action_noise, GaussianNoise)
    assert float(model.action_noise.sigma[0]) == pytest.approx(0.2)
    assert model.actor.mu[-2].weight.abs().max() <= 3e-3


def test_other_algorithms_are_checked_against_their_own_arguments():
    config = parse_entry({**TINY, "policy_delay": 3, "target_policy_noise": 0.1}, "Pendulum-v1", algo="td3")
    assert config.algo_class.__name__ == "TD3"
    with pytest.raises(HyperparamsError, match="key 'policy_delay': unknown key for SAC"):
        parse_entry({**TINY, "policy_delay": 3}, "Pendulum-v1", algo="sac")
    with pytest.raises(HyperparamsError, match="key 'ent_coef'"):
        parse_entry({**TINY, "ent_coef": "auto_x"}, "Pendulum-v1", algo="sac")


# --- the shipped file -------------------------------------------------------------------------------------------------


def test_shipped_file_checks_and_top_level_copy_is_the_same_file():
    configs = check_file(DEFAULT_HYPERPARAMS)
    assert {"default", "Pendulum-v1", "FetchReach-v4", "Humanoid-v5"} <= set(configs)
    top_level = REPO / "hyperparams" / "ddpg_ext.yml"
    assert top_level.exists(), "hyperparams/ddpg_ext.yml must exist at the top of the repository"
    assert top_level.resolve() == DEFAULT_HYPERPARAMS.resolve(), "the top-level file must link to the package's copy"


def test_every_entry_is_marked_tuned_or_untuned():
    lines = DEFAULT_HYPERPARAMS.read_text().splitlines()
    entries = list(yaml.safe_load(DEFAULT_HYPERPARAMS.read_text()))
    marks = {}
    for i, line in enumerate(lines):
        match = re.match(r"^([^\s#][^:]*):", line)
        if match:
            comments = []
            j = i - 1
            while j >= 0 and lines[j].startswith("#"):
                comments.append(lines[j])
                j -= 1
            status = [re.search(r"status: (tuned|untuned)", c) for c in comments]
            marks[match.group(1)] = next((s.group(1) for s in status if s), None)
    assert set(marks) == set(entries)
    assert all(marks.values()), (
        f"entries without a 'status: tuned|untuned' comment: {[k for k, v in marks.items() if not v]}"
    )
    tuned = [k for k, v in marks.items() if v == "tuned"]
    docs = (REPO / "docs" / "hyperparams.rst").read_text()
    for env_id in tuned:
        assert env_id in docs, f"tuned entry {env_id} has no result in docs/hyperparams.rst"


def test_noise_theta_is_the_ou_noises_theta(tmp_path):
    from sb3_ddpg_ext.run.build import build_run

    path = tmp_path / "theta.yml"
    path.write_text(
        "Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n  noise_type: 'ornstein-uhlenbeck'\n"
        "  noise_std: 0.3\n  noise_theta: 0.6\n"
    )
    run = build_run(read_hyperparams("Pendulum-v1", path), seed=0, with_eval_env=False)
    assert run.model.action_noise.theta == 0.6
    run.close()
    path.write_text("Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n  noise_type: 'normal'\n"
                    "  noise_std: 0.3\n  noise_theta: 0.6\n")  # fmt: skip
    with pytest.raises(HyperparamsError, match=r"key 'noise_theta'.*Ornstein-Uhlenbeck"):
        read_hyperparams("Pendulum-v1", path)
    path.write_text("Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n  noise_type: 'ornstein-uhlenbeck'\n"
                    "  noise_std: 0.3\n  noise_theta: -1\n")  # fmt: skip
    with pytest.raises(HyperparamsError, match="key 'noise_theta'"):
        read_hyperparams("Pendulum-v1", path)


def test_td3_options_are_entry_keys(tmp_path):
    from sb3_ddpg_ext.run.build import build_run

    path = tmp_path / "td3.yml"
    path.write_text(
        "Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n  policy_delay: 2\n  target_policy_noise: 0.2\n"
        '  target_noise_clip: 0.5\n  policy_kwargs: "dict(net_arch=[16, 16], n_critics=2)"\n'
    )
    config = read_hyperparams("Pendulum-v1", path)
    assert config.model_kwargs["policy_delay"] == 2 and config.model_kwargs["policy_kwargs"]["n_critics"] == 2
    run = build_run(config, seed=0, with_eval_env=False)
    model = run.model
    assert (model.policy_delay, model.target_policy_noise, model.target_noise_clip) == (2, 0.2, 0.5)
    assert model.critic.n_critics == 2
    run.close()
    for line, message in (
        ("policy_delay: 0", r"key 'policy_delay': policy_delay must be at least 1, got 0"),
        ("policy_delay: 1.5", r"key 'policy_delay': policy_delay must be an integer"),
        ("target_policy_noise: true", r"key 'target_policy_noise': target_policy_noise must be a number"),
        ("target_noise_clip: -0.5", r"key 'target_noise_clip': target_noise_clip must be non-negative"),
        ('policy_kwargs: "dict(n_critics=0)"', r"key 'policy_kwargs': n_critics must be at least 1, got 0"),
    ):
        path.write_text(f"Pendulum-v1:\n  n_timesteps: 100\n  policy: 'MlpPolicy'\n  {line}\n")
        with pytest.raises(HyperparamsError, match=message):
            read_hyperparams("Pendulum-v1", path)
