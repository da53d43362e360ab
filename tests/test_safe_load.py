"""
Model files that cannot run code: ``DDPG.save`` writes a JSON manifest beside SB3's ``data``, and
``DDPG.load(path, weights_only=True)`` (the default of the Zoo hand-over and of checkpoint resume) rebuilds the model
from it without unpickling anything. A poisoned zip (a cloudpickle payload in ``data`` that creates a sentinel file)
shows that no code runs there, and that the payload does run on the unpickling paths.
"""

import base64
import io
import json
import pathlib
import zipfile
from pathlib import Path

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import SMALL, small_model
from gymnasium import spaces
from stable_baselines3 import DDPG as SB3DDPG
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.save_util import load_from_zip_file

from sb3_ddpg_ext import DDPG, AdaptiveParamNoise, GaussianNoise, OUNoise
from sb3_ddpg_ext.noise import BaseNoise
from sb3_ddpg_ext.persistence.manifest import MANIFEST, ModelFileError, NoManifestError

OBS = np.random.default_rng(0).uniform(-1, 1, size=(16, 3)).astype(np.float32)


class Payload:
    """Unpickling it creates the sentinel file: the attacker's code, harmless."""

    def __init__(self, sentinel: Path):
        self.sentinel = str(sentinel)

    def __reduce__(self):
        return (pathlib.Path(self.sentinel).touch, ())


def rewrite_zip(path: Path, **members: bytes) -> None:
    """Replace (or add) members of a zip."""
    with zipfile.ZipFile(path) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    contents.update(members)
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in contents.items():
            archive.writestr(name, data)


def poison(path: Path, sentinel: Path) -> None:
    """Add to ``data`` a key nothing reads, holding a cloudpickle blob that creates ``sentinel`` when unpickled."""
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    blob = base64.b64encode(cloudpickle.dumps(Payload(sentinel))).decode()
    data["nothing_reads_this"] = {":type:": "<class 'object'>", ":serialized:": blob}
    rewrite_zip(path, data=json.dumps(data).encode())


def edit_manifest(path: Path, edit) -> None:
    with zipfile.ZipFile(path) as archive:
        manifest = json.loads(archive.read(MANIFEST))
    edit(manifest)
    rewrite_zip(path, **{MANIFEST: json.dumps(manifest).encode()})


def trained(env="Pendulum-v1", steps=40, **kwargs) -> DDPG:
    kwargs.setdefault("batch_size", 16)
    kwargs.setdefault("buffer_size", 500)
    model = small_model(env, **kwargs)
    model.learn(steps)
    return model


def same_tensors(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        same_tensors(a[k], b[k]) if isinstance(a[k], dict) else th.equal(th.as_tensor(a[k]), th.as_tensor(b[k]))
        for k in a
    )


def assert_acts_alike(original: DDPG, loaded: DDPG, obs=OBS) -> None:
    """Same predictions, weights, optimiser states, counters, and the same next noise draws."""
    np.testing.assert_array_equal(
        original.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0]
    )
    assert same_tensors(original.policy.state_dict(), loaded.policy.state_dict())
    for name in ("actor", "critic"):
        saved, rebuilt = getattr(original, name).optimizer.state_dict(), getattr(loaded, name).optimizer.state_dict()
        assert same_tensors(saved["state"], rebuilt["state"])
        assert saved["param_groups"] == rebuilt["param_groups"]
    for name in ("num_timesteps", "_n_updates", "_episode_num", "n_envs", "seed", "gamma", "tau", "batch_size"):
        assert getattr(original, name) == getattr(loaded, name), name
    assert original.exploration.scale == loaded.exploration.scale
    assert original.exploration.schedule == loaded.exploration.schedule
    if isinstance(original.action_noise, BaseNoise):  # SB3's noises draw from NumPy's global generator
        assert type(original.action_noise) is type(loaded.action_noise)
        for _ in range(3):
            np.testing.assert_array_equal(original.action_noise(), loaded.action_noise())
    param_noise = original.exploration.param_noise
    if param_noise is not None:
        rebuilt = loaded.exploration.param_noise
        assert (param_noise.std, param_noise.target, param_noise._last_adaptation) == (
            rebuilt.std,
            rebuilt.target,
            rebuilt._last_adaptation,
        )
        obs_tensor = th.as_tensor(obs)
        with th.no_grad():
            assert th.equal(param_noise.perturbed_actor(obs_tensor), rebuilt.perturbed_actor(obs_tensor))
        np.testing.assert_array_equal(param_noise.generator.standard_normal(4), rebuilt.generator.standard_normal(4))


# --- a poisoned zip ---------------------------------------------------------------------------------------------------


@pytest.fixture
def poisoned(tmp_path):
    """A trained model, its zip with a payload in ``data``, and the payload's sentinel (absent)."""
    model = trained(action_noise=OUNoise(np.zeros(1), 0.2), noise_schedule="lin_1_0.1")
    path = tmp_path / "poisoned.zip"
    model.save(path)
    sentinel = tmp_path / "PWNED"
    poison(path, sentinel)
    return model, path, sentinel


def test_weights_only_load_of_a_poisoned_zip_runs_no_code_and_acts_alike(poisoned):
    model, path, sentinel = poisoned
    loaded = DDPG.load(path, weights_only=True)
    assert not sentinel.exists()
    assert_acts_alike(model, loaded)
    DDPG.load(path)  # the plain call: weights-only by default
    assert not sentinel.exists()
    # The payload is real: the unpickling load (SB3's, weights_only=False) runs it
    DDPG.load(path, weights_only=False)
    assert sentinel.exists()


def zoo_logs(tmp_path: Path, zip_path: Path) -> Path:
    """A Zoo log folder holding ``zip_path`` as the ddpg_ext run ``Pendulum-v1_1``."""
    run = tmp_path / "logs" / "ddpg_ext" / "Pendulum-v1_1"
    run.mkdir(parents=True)
    (run / "Pendulum-v1.zip").write_bytes(zip_path.read_bytes())
    return tmp_path / "logs"


def test_zoo_enjoy_and_trained_agent_run_no_code_by_default(poisoned, tmp_path, capsys):
    pytest.importorskip("rl_zoo3")
    from sb3_ddpg_ext import zoo

    _, path, sentinel = poisoned
    logs = zoo_logs(tmp_path, path)
    enjoy = ["enjoy", "--algo", "ddpg_ext", "--env", "Pendulum-v1", "-f", str(logs), "--no-render", "-n", "5"]
    assert zoo.main(enjoy) == 0
    assert not sentinel.exists()
    train = ["train", "--algo", "ddpg_ext", "--env", "Pendulum-v1", "-f", str(tmp_path / "more"), "-n", "20"]
    train += ["--eval-freq", "-1", "-i", str(path), "-params", "learning_starts:10"]
    assert zoo.main(train) == 0
    assert not sentinel.exists()
    continued = DDPG.load(tmp_path / "more" / "ddpg_ext" / "Pendulum-v1_1" / "Pendulum-v1.zip", weights_only=True)
    assert continued.num_timesteps == 20

    # --unsafe-pickle unpickles: the payload runs (this is what the flag is for: files you trust)
    assert zoo.main([*enjoy, "--unsafe-pickle"]) == 0
    assert sentinel.exists()
    sentinel.unlink()
    assert zoo.main([*train, "--unsafe-pickle"]) == 0
    assert sentinel.exists()


def test_zoo_refuses_to_unpickle_other_algorithms_without_the_flag(tmp_path, capsys):
    pytest.importorskip("rl_zoo3")
    from sb3_ddpg_ext import zoo

    logs = tmp_path / "logs"
    for algo in ("td3", "sac", "ddpg"):
        capsys.readouterr()
        status = zoo.main(["enjoy", "--algo", algo, "--env", "Pendulum-v1", "-f", str(logs), "--no-render"])
        err = capsys.readouterr().err.strip()
        assert status == 2 and len(err.splitlines()) == 1 and "--unsafe-pickle" in err, err
    status = zoo.main(["train", "--algo", "td3", "--env", "Pendulum-v1", "-i", str(tmp_path / "x.zip"), "-n", "10"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1 and "--unsafe-pickle" in err and "--trained-agent" in err


def test_zoo_enjoy_of_a_zip_without_manifest_names_the_flag(tmp_path, capsys):
    pytest.importorskip("rl_zoo3")
    from sb3_ddpg_ext import zoo

    SB3DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=SMALL).save(tmp_path / "sb3.zip")
    logs = zoo_logs(tmp_path, tmp_path / "sb3.zip")
    capsys.readouterr()
    status = zoo.main(["enjoy", "--algo", "ddpg_ext", "--env", "Pendulum-v1", "-f", str(logs), "--no-render"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "no manifest.json" in err and "--unsafe-pickle" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("algo_class", [TD3, SB3DDPG])
def test_sb3_zip_weights_only_is_a_clear_error(tmp_path, algo_class):
    algo_class("MlpPolicy", "Pendulum-v1", policy_kwargs=SMALL).save(tmp_path / "sb3.zip")
    with pytest.raises(NoManifestError, match=r"no manifest\.json.*weights_only=False.*only for files you trust"):
        DDPG.load(tmp_path / "sb3.zip", weights_only=True)
    with pytest.raises(NoManifestError, match=r"weights_only=False"):
        DDPG.load(tmp_path / "sb3.zip")  # weights-only is the default
    assert isinstance(DDPG.load(tmp_path / "sb3.zip", weights_only=False), DDPG)  # trusted: unpickled
    assert isinstance(NoManifestError("x"), ValueError)


# --- round trips ------------------------------------------------------------------------------------------------------


class DictObsEnv(gym.Env):
    """A small env with Dict observations (two Boxes), for MultiInputPolicy."""

    observation_space = spaces.Dict(
        {"position": spaces.Box(-1, 1, (2,), np.float32), "velocity": spaces.Box(-5, 5, (1,), np.float64)}
    )
    action_space = spaces.Box(-1, 1, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self.t += 1
        return self.observation_space.sample(), -float(np.sum(np.square(action))), False, self.t >= 15, {}


ROUND_TRIPS = {
    "ou_schedule": dict(action_noise=OUNoise(np.zeros(1), 0.2, theta=0.3), noise_schedule="cos_1_0.2"),
    "gaussian_lr_schedules": dict(
        action_noise=GaussianNoise(np.zeros(1), 0.1), learning_rate="lin_1e-3", critic_learning_rate="exp_1e-3_1e-4"
    ),
    "param_noise": dict(param_noise=AdaptiveParamNoise(adaptation_interval=5), noise_schedule="lin_1_0.5"),
    "several_envs": dict(n_envs=3, action_noise=OUNoise(np.zeros(1), 0.3), noise_schedule=0.5),
    "sb3_noise": dict(n_envs=2, action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))),
    "sb3_ou_noise": dict(action_noise=OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.1 * np.ones(1))),
    "huber_clip_decay": dict(critic_loss="huber", max_grad_norm=1.0, critic_weight_decay=1e-3, train_freq=(2, "step")),
    "td3_options": dict(
        policy_kwargs=dict(net_arch=[16, 16], n_critics=2),
        policy_delay=2,
        target_policy_noise=0.2,
        target_noise_clip=0.3,
    ),
}


@pytest.mark.parametrize("case", list(ROUND_TRIPS))
def test_round_trip_weights_only_acts_alike(tmp_path, case):
    kwargs = dict(ROUND_TRIPS[case])
    if case == "gaussian_lr_schedules":
        from sb3_ddpg_ext import parse_schedule

        kwargs["learning_rate"] = parse_schedule(kwargs["learning_rate"])
        kwargs["critic_learning_rate"] = parse_schedule(kwargs["critic_learning_rate"])
    env = make_vec_env("Pendulum-v1", n_envs=kwargs.pop("n_envs", 1), seed=0)
    model = trained(env, steps=60, **kwargs)
    model.save(tmp_path / "model")  # SB3 adds the suffix: so do we
    loaded = DDPG.load(tmp_path / "model.zip", weights_only=True)
    assert_acts_alike(model, loaded, obs=OBS[: model.n_envs] if model.n_envs > 1 else OBS)
    assert loaded.learning_rate == model.learning_rate
    assert loaded.critic_learning_rate == model.critic_learning_rate
    assert loaded.train_freq == model.train_freq and loaded.critic_loss == model.critic_loss
    for name in ("policy_delay", "target_policy_noise", "target_noise_clip"):
        assert getattr(loaded, name) == getattr(model, name)
    assert loaded.critic.n_critics == model.critic.n_critics
    if model.action_noise is not None:
        # Both loads seed NumPy's global generator (and SB3's noises, which draw from it) from the model's seed
        draws = []
        for weights_only in (True, False):
            noise = DDPG.load(tmp_path / "model.zip", weights_only=weights_only).action_noise
            draws.append([noise() for _ in range(3)])
        np.testing.assert_array_equal(draws[0], draws[1])


def test_dict_observations_multi_input_policy(tmp_path):
    env = make_vec_env(DictObsEnv, n_envs=2, seed=0)
    model = DDPG(
        "MultiInputPolicy", env, learning_starts=10, batch_size=8, buffer_size=200, seed=0, policy_kwargs=SMALL,
        action_noise=OUNoise(np.zeros(2), 0.2),
    )  # fmt: skip
    model.learn(40)
    model.save(tmp_path / "dict.zip")
    loaded = DDPG.load(tmp_path / "dict.zip", weights_only=True)
    obs = {key: np.stack([space.sample() for _ in range(2)]) for key, space in DictObsEnv.observation_space.items()}
    assert_acts_alike(model, loaded, obs=obs)
    assert loaded.observation_space == model.observation_space
    for key in ("position", "velocity"):
        np.testing.assert_array_equal(loaded._last_obs[key], model._last_obs[key])


@pytest.mark.parametrize("td3", [False, True])
def test_weights_only_and_unpickling_loads_train_on_identically(tmp_path, td3):
    """Both loads give the same model: trained on with the same env, they end with the same weights, bit for bit."""
    options = (
        dict(policy_kwargs=dict(net_arch=[16, 16], n_critics=2), policy_delay=2, target_policy_noise=0.2) if td3 else {}
    )
    model = trained(make_vec_env("Pendulum-v1", n_envs=2, seed=0), action_noise=OUNoise(np.zeros(1), 0.2), **options)
    model.save(tmp_path / "m.zip")
    results = []
    for weights_only in (False, True):
        env = make_vec_env("Pendulum-v1", n_envs=2, seed=5)
        loaded = DDPG.load(tmp_path / "m.zip", env=env, weights_only=weights_only)
        loaded.learn(30, reset_num_timesteps=False)
        results.append(loaded)
    assert same_tensors(results[0].policy.state_dict(), results[1].policy.state_dict())
    assert results[0].num_timesteps == results[1].num_timesteps == 70


def test_sb3_reads_our_zip_and_file_objects_work(tmp_path):
    model = trained(action_noise=OUNoise(np.zeros(1), 0.2))
    buffer = io.BytesIO()
    model.save(buffer)
    buffer.seek(0)
    assert_acts_alike(model, DDPG.load(buffer, weights_only=True))
    model.save(tmp_path / "m.zip")
    data, params, _ = load_from_zip_file(tmp_path / "m.zip")  # SB3's own reader: the manifest is one more member
    assert data["num_timesteps"] == model.num_timesteps
    assert set(params) == {"policy", "actor.optimizer", "critic.optimizer"}
    assert_acts_alike(model, DDPG.load(tmp_path / "m.zip", weights_only=False))  # SB3's load, unchanged
    # weights-only, the default, rebuilds the same model as SB3's unpickling load
    assert_acts_alike(DDPG.load(tmp_path / "m.zip", weights_only=False), DDPG.load(tmp_path / "m.zip"))


def test_env_given_must_match_the_saved_spaces(tmp_path):
    model = trained()
    model.save(tmp_path / "m.zip")
    loaded = DDPG.load(tmp_path / "m.zip", env=make_vec_env("Pendulum-v1", n_envs=2), weights_only=True)
    assert loaded.n_envs == 2 and loaded._last_obs is None  # force_reset, as SB3
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        DDPG.load(tmp_path / "m.zip", env=make_vec_env("MountainCarContinuous-v0"), weights_only=True)


# --- what weights-only loading refuses --------------------------------------------------------------------------------


def test_a_callable_without_a_string_form_is_recorded_and_refused(tmp_path):
    model = small_model(learning_rate=lambda progress: 1e-3 * progress)
    model.save(tmp_path / "m.zip")
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        manifest = json.loads(archive.read(MANIFEST))
    assert any(item.startswith("learning_rate") for item in manifest["not_representable"])
    with pytest.raises(ModelFileError, match=r"learning_rate=.*weights_only=False"):
        DDPG.load(tmp_path / "m.zip", weights_only=True)
    assert DDPG.load(tmp_path / "m.zip", weights_only=False).num_timesteps == 0  # the trusted path still reads it


def test_policy_kwargs_outside_the_whitelist_are_refused(tmp_path):
    class MyActivation(th.nn.ReLU):
        pass

    small_model(policy_kwargs=dict(net_arch=[8], activation_fn=MyActivation)).save(tmp_path / "m.zip")
    with pytest.raises(ModelFileError, match=r"policy_kwargs: .*MyActivation.*not among the safe names"):
        DDPG.load(tmp_path / "m.zip", weights_only=True)


def test_policy_kwargs_written_in_the_safe_literal_form(tmp_path):
    policy_kwargs = dict(net_arch=dict(pi=[8], qf=[8, 8]), activation_fn=th.nn.Tanh, optimizer_kwargs=dict(eps=1e-5))
    model = small_model(policy_kwargs=policy_kwargs)
    model.save(tmp_path / "m.zip")
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        written = json.loads(archive.read(MANIFEST))["arguments"]["policy_kwargs"]
    assert written == "dict(net_arch=dict(pi=[8], qf=[8, 8]), activation_fn=nn.Tanh, optimizer_kwargs=dict(eps=1e-05))"
    assert DDPG.load(tmp_path / "m.zip", weights_only=True).policy_kwargs == policy_kwargs


HOSTILE = {
    "gamma": (lambda m: m["arguments"].update(gamma=7), r"gamma must be"),
    "critic_loss": (lambda m: m["arguments"].update(critic_loss="bogus"), r"critic_loss must be one of"),
    "policy_kwargs_import": (
        lambda m: m["arguments"].update(policy_kwargs="dict(net_arch=__import__('os').system('touch PWNED'))"),
        r"calling .*__import__.* is not allowed",
    ),
    "policy_kwargs_attribute": (
        lambda m: m["arguments"].update(policy_kwargs="dict(activation_fn=os.system)"),
        r"attribute access 'os.system' is not allowed",
    ),
    "buffer_class": (lambda m: m["arguments"].update(replay_buffer_class="os.system"), r"replay_buffer_class"),
    "unknown_argument": (lambda m: m["arguments"].update(env_kwargs={}), r"unknown arguments \['env_kwargs'\]"),
    "noise_class": (lambda m: m["action_noise"].update({"class": "os.system"}), r"unknown noise class"),
    "noise_sigma": (
        lambda m: m["action_noise"]["sigma"].update(data=[-1.0]),
        r"sigma must be finite and non-negative",
    ),
    "generator": (
        lambda m: m["action_noise"]["generator"].update(bit_generator="MT19937"),
        r"bit generator must be one of",
    ),
    "space_dtype": (lambda m: m["observation_space"].update(dtype="object"), r"dtype must be one of"),
    "counter": (lambda m: m["counters"].update(num_timesteps=-3), r"num_timesteps must be at least 0"),
    "schedule": (lambda m: m["exploration"].update(noise_schedule="sin_1"), r"unknown schedule 'sin_1'"),
    "policy": (lambda m: m.update(policy="os.system"), r"policy must be one of"),
    "format": (lambda m: m.update(format_version=99), r"manifest format 99"),
    "policy_delay": (lambda m: m["arguments"].update(policy_delay=0), r"policy_delay must be at least 1, got 0"),
    "target_noise": (lambda m: m["arguments"].update(target_policy_noise=-0.1), r"target_policy_noise must be"),
    "n_critics": (lambda m: m["arguments"].update(policy_kwargs="dict(n_critics=0)"), r"n_critics must be at least 1"),
    "not_representable": (lambda m: m["not_representable"].append("x: y"), r"weights_only=False"),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_manifest_values_are_refused(tmp_path, case):
    edit, message = HOSTILE[case]
    trained(action_noise=OUNoise(np.zeros(1), 0.2), steps=20).save(tmp_path / "m.zip")
    edit_manifest(tmp_path / "m.zip", edit)
    with pytest.raises(ValueError, match=message):
        DDPG.load(tmp_path / "m.zip", weights_only=True)
    assert not (tmp_path / "PWNED").exists()


def test_load_kwargs_pass_the_constructor_checks(tmp_path):
    trained(steps=20, action_noise=GaussianNoise(np.zeros(1), 0.1)).save(tmp_path / "m.zip")
    with pytest.raises(ValueError, match="gamma must be"):
        DDPG.load(tmp_path / "m.zip", weights_only=True, gamma=5.0)
    with pytest.raises(ValueError, match="tau must be"):
        DDPG.load(tmp_path / "m.zip", weights_only=True, tau=-2.0)
    loaded = DDPG.load(tmp_path / "m.zip", weights_only=True, gamma=0.9, noise_schedule="lin_1_0.3")
    assert loaded.gamma == 0.9 and str(loaded.exploration.schedule) == "lin_1_0.3"


def test_a_tensor_file_that_is_not_tensors_is_refused(tmp_path):
    """The .pth files are read with torch's weights-only unpickler: a pickled payload there is refused too."""
    trained(steps=20).save(tmp_path / "m.zip")
    sentinel = tmp_path / "PWNED"
    buffer = io.BytesIO()
    th.save({"payload": Payload(sentinel)}, buffer)
    rewrite_zip(tmp_path / "m.zip", **{"policy.pth": buffer.getvalue()})
    with pytest.raises(ModelFileError, match=r"policy\.pth cannot be read weights-only"):
        DDPG.load(tmp_path / "m.zip", weights_only=True)
    assert not sentinel.exists()


def test_her_fetch_reach_round_trip(tmp_path):
    """Dict observations of a goal env, HER's replay buffer and its kwargs (skipped where Fetch cannot be built)."""
    gymnasium_robotics = pytest.importorskip("gymnasium_robotics")
    from stable_baselines3 import HerReplayBuffer

    gym.register_envs(gymnasium_robotics)
    try:
        env = make_vec_env("FetchReach-v4", n_envs=1, seed=0)
    except Exception as error:  # MuJoCo versions that Fetch does not run on (see DESIGN.md)
        pytest.skip(f"FetchReach-v4 cannot be built here: {error}")
    kwargs = dict(n_sampled_goal=2, goal_selection_strategy="future")
    model = DDPG(
        "MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs=kwargs, learning_starts=60,
        batch_size=16, buffer_size=1000, seed=0, policy_kwargs=SMALL, action_noise=GaussianNoise(np.zeros(4), 0.1),
    )  # fmt: skip
    model.learn(80)
    model.save(tmp_path / "her.zip")
    loaded = DDPG.load(tmp_path / "her.zip", env=env, weights_only=True, force_reset=False)
    obs = {key: value[None] for key, value in env.observation_space.sample().items()}
    assert_acts_alike(model, loaded, obs=obs)
    assert loaded.replay_buffer_class is HerReplayBuffer and loaded.replay_buffer_kwargs == kwargs
    # Without its env, HER cannot sample goals: SB3's load stops with an assertion, ours says what to pass
    with pytest.raises(ValueError, match=r"her\.zip: this model replays with HerReplayBuffer.*env=env") as caught:
        DDPG.load(tmp_path / "her.zip")
    assert "do not fit" not in str(caught.value)


def test_the_zoo_linear_schedule_is_written_as_its_string_form(tmp_path):
    utils = pytest.importorskip("rl_zoo3.utils")
    small_model(learning_rate=utils.linear_schedule(1e-3)).save(tmp_path / "m.zip")
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        manifest = json.loads(archive.read(MANIFEST))
    assert manifest["arguments"]["learning_rate"] == "lin_0.001"
    assert manifest["approximations"] and manifest["not_representable"] == []
    loaded = DDPG.load(tmp_path / "m.zip", weights_only=True)
    assert loaded.lr_schedule(0.5) == pytest.approx(5e-4)


# --- every save/load option and every observation space of SB3's DDPG (issue 28) ------------------------------------

#: Attributes a user may leave out with ``save(exclude=[...])``, the value they are given before saving (not the
#: constructor's default), and how to read it back
EXCLUDABLE = {
    "verbose": (lambda m: setattr(m, "verbose", 2), lambda m: m.verbose),
    "gamma": (lambda m: setattr(m, "gamma", 0.9), lambda m: m.gamma),
    "learning_rate": (lambda m: setattr(m, "learning_rate", 5e-4), lambda m: m.learning_rate),
    "tensorboard_log": (lambda m: setattr(m, "tensorboard_log", "/secret/path"), lambda m: m.tensorboard_log),
    "action_noise": (lambda m: None, lambda m: type(m.action_noise)),
    "exploration": (lambda m: None, lambda m: (str(m.exploration.schedule), m.exploration.scale)),
    "num_timesteps": (lambda m: None, lambda m: m.num_timesteps),
    "_last_obs": (lambda m: None, lambda m: None if m._last_obs is None else m._last_obs.tolist()),
    "ep_info_buffer": (lambda m: None, lambda m: None if m.ep_info_buffer is None else list(m.ep_info_buffer)),
    "check_finite": (lambda m: setattr(m, "check_finite", False), lambda m: m.check_finite),
}


def sb3_reference_and_ours(path, **load_kwargs):
    """SB3's own load of the file (unpickling: the reference for save/load's options) and the default load."""
    return DDPG.load(path, weights_only=False, **load_kwargs), DDPG.load(path, **load_kwargs)


@pytest.mark.parametrize("name", list(EXCLUDABLE))
def test_save_exclude_is_applied_as_sb3_applies_it(tmp_path, name):
    """What ``save(exclude=...)`` leaves out of SB3's data is out of the manifest too: the constructor's default comes
    back, as with SB3's load (which is the reference here), and the value is nowhere in the file."""
    change, read = EXCLUDABLE[name]
    schedule = {} if name == "action_noise" else {"noise_schedule": "lin_1_0.5"}  # (a schedule needs a noise)
    model = trained(steps=120, action_noise=OUNoise(np.zeros(1), 0.2), **schedule)
    change(model)
    model.save(tmp_path / "m.zip", exclude=[name])
    reference, ours = sb3_reference_and_ours(tmp_path / "m.zip")
    assert read(ours) == read(reference) != read(model)
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        manifest = json.loads(archive.read(MANIFEST))
    assert name in manifest["excluded"] and name not in manifest["saved"]
    if name == "tensorboard_log":
        assert b"/secret/path" not in pathlib.Path(tmp_path / "m.zip").read_bytes()
    # what is not excluded still comes back
    np.testing.assert_array_equal(model.predict(OBS, deterministic=True)[0], ours.predict(OBS, deterministic=True)[0])
    assert same_tensors(model.policy.state_dict(), ours.policy.state_dict())


def test_save_include_and_load_custom_objects_as_sb3(tmp_path, capsys):
    """SB3's test_exclude_include_saved_params, through the default (weights-only) load."""
    model = small_model(verbose=2)
    model.save(tmp_path / "m.zip", exclude=["verbose"])
    assert DDPG.load(tmp_path / "m.zip").verbose == 0
    model.save(tmp_path / "m.zip", exclude=["verbose"], include=["verbose"])
    custom = dict(learning_rate=2e-5, dummy=1.0)
    for loaded in sb3_reference_and_ours(tmp_path / "m.zip", custom_objects=custom, print_system_info=True):
        assert loaded.verbose == 2 and loaded.learning_rate == 2e-5 and not hasattr(loaded, "dummy")
        assert loaded.lr_schedule(1.0) == pytest.approx(2e-5)
    assert "== SAVED MODEL ==" in capsys.readouterr().out
    # a custom object replaces only what data holds: an excluded attribute keeps the constructor's default
    model.save(tmp_path / "m.zip", exclude=["learning_rate"])
    for loaded in sb3_reference_and_ours(tmp_path / "m.zip", custom_objects=dict(learning_rate=2e-5)):
        assert loaded.learning_rate == 1e-3


def test_custom_objects_apply_to_a_manifest_of_0_1_1():
    """A manifest without the record of data's keys (0.1.1, 0.2.0): custom objects replace what SB3 saves by default."""
    data = Path(__file__).parent / "data"
    for loaded in sb3_reference_and_ours(data / "ddpg_v011.zip", custom_objects=dict(gamma=0.5, dummy=1)):
        assert loaded.gamma == 0.5 and not hasattr(loaded, "dummy")


def test_attributes_set_on_the_model_or_included_come_back_or_are_refused(tmp_path):
    model = small_model()
    model.note = "run 7"  # an attribute of the user's: SB3's data holds it, and SB3's load sets it
    model.save(tmp_path / "m.zip")
    assert all(loaded.note == "run 7" for loaded in sb3_reference_and_ours(tmp_path / "m.zip"))
    model.obj = object()  # no plain JSON form: weights-only refuses, naming it (SB3's load unpickles it)
    model.save(tmp_path / "m.zip")
    with pytest.raises(ModelFileError, match=r"obj: saved in data .* as a object.*weights_only=False"):
        DDPG.load(tmp_path / "m.zip")
    del model.obj
    model.learn(20)
    model.save(tmp_path / "m.zip", include=["replay_buffer"])  # SB3's load restores the pickled buffer
    with pytest.raises(ModelFileError, match=r"replay_buffer: .*only unpickling restores.*weights_only=False"):
        DDPG.load(tmp_path / "m.zip")
    assert DDPG.load(tmp_path / "m.zip", weights_only=False).replay_buffer.size() == model.replay_buffer.size()


def test_a_hostile_attribute_cannot_shadow_a_method_or_an_object(tmp_path):
    small_model().save(tmp_path / "m.zip")
    for name, value in (("train", 1), ("replay_buffer", 1), ("policy_aliases", {}), ("note", [1, 2])):
        edit_manifest(tmp_path / "m.zip", lambda m, name=name, value=value: m.update(attributes={name: value}))
        with pytest.raises(ModelFileError, match=rf"attributes: '{name}'"):
            DDPG.load(tmp_path / "m.zip")


@pytest.mark.parametrize("name", ["policy_class", "observation_space", "action_space"])
def test_a_file_saved_without_what_no_load_can_rebuild_from_is_one_clear_error(tmp_path, name):
    small_model().save(tmp_path / "m.zip", exclude=[name])
    with pytest.raises(ModelFileError, match=rf"saved with {name} excluded") as caught:
        DDPG.load(tmp_path / "m.zip")
    assert "\n" not in str(caught.value)
    with pytest.raises(KeyError):  # SB3's own load cannot either
        DDPG.load(tmp_path / "m.zip", weights_only=False)


class SpaceEnv(gym.Env):
    """An env with the observation space it is given (and a Box action), for the spaces of off-policy SB3."""

    action_space = spaces.Box(-1, 1, (2,), np.float32)

    def __init__(self, observation_space):
        self.observation_space = observation_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.observation_space.seed(seed)
        self.t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self.t += 1
        return self.observation_space.sample(), -float(np.sum(np.square(action))), False, self.t >= 15, {}


SPACES = {
    # (SB3's one-hot preprocessing takes neither a start other than 0 nor a MultiDiscrete of two dimensions)
    "discrete": spaces.Discrete(5),
    "multi_discrete": spaces.MultiDiscrete([4, 3, 2]),
    "multi_binary": spaces.MultiBinary(4),
    "multi_binary_2d": spaces.MultiBinary([3, 2]),
    "dict": spaces.Dict(
        {
            "bits": spaces.MultiBinary(4),
            "choice": spaces.Discrete(3),
            "counts": spaces.MultiDiscrete([3, 5]),
            "position": spaces.Box(-1, 1, (2,), np.float32),
        }
    ),
}


@pytest.mark.parametrize("case", list(SPACES))
def test_every_observation_space_of_off_policy_sb3_loads_weights_only(tmp_path, case):
    space = SPACES[case]
    env = make_vec_env(lambda: SpaceEnv(space), n_envs=2, seed=0)
    policy = "MultiInputPolicy" if isinstance(space, spaces.Dict) else "MlpPolicy"
    model = DDPG(policy, env, learning_starts=10, batch_size=8, buffer_size=200, seed=0, policy_kwargs=SMALL)
    model.learn(40)
    model.save(tmp_path / "m.zip")
    loaded = DDPG.load(tmp_path / "m.zip")
    obs = env.reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    assert loaded.observation_space == model.observation_space
    last = model._last_obs if isinstance(space, spaces.Dict) else {"": model._last_obs}
    rebuilt = loaded._last_obs if isinstance(space, spaces.Dict) else {"": loaded._last_obs}
    for key, value in last.items():
        np.testing.assert_array_equal(rebuilt[key], value)
        assert rebuilt[key].dtype == value.dtype
    assert DDPG.load(tmp_path / "m.zip", env=env).observation_space == space  # the env's space matches the file's


HOSTILE_SPACES = {
    "nvec": ({"type": "MultiDiscrete", "nvec": {"dtype": "int64", "shape": [1], "data": [0]}}, r"nvec must be"),
    "nvec_float": ({"type": "MultiDiscrete", "nvec": {"dtype": "float64", "shape": [1], "data": [3.0]}}, "integers"),
    "nvec_huge": (
        {"type": "MultiDiscrete", "nvec": {"dtype": "int64", "shape": [2], "data": [2**62, 2**62]}},
        r"at least|do not fit",
    ),
    "binary_zero": ({"type": "MultiBinary", "n": 0}, r"n must be at least 1"),
    "binary_empty": ({"type": "MultiBinary", "n": []}, r"non-empty list"),
    "binary_huge": ({"type": "MultiBinary", "n": 10**12}, r"at least"),
}


@pytest.mark.parametrize("case", list(HOSTILE_SPACES))
def test_hostile_spaces_are_refused(tmp_path, case):
    space, message = HOSTILE_SPACES[case]
    small_model().save(tmp_path / "m.zip")

    def edit(manifest):
        if space["type"] == "MultiDiscrete":
            space.setdefault("dtype", "int64")
            nvec = space["nvec"]
            space.setdefault("start", {"dtype": "int64", "shape": nvec["shape"], "data": [0] * len(nvec["data"])})
        manifest["observation_space"] = space
        manifest["rollout"]["_last_obs"] = manifest["rollout"]["_last_original_obs"] = None

    edit_manifest(tmp_path / "m.zip", edit)
    with pytest.raises(ModelFileError, match=message):
        DDPG.load(tmp_path / "m.zip")


def test_sb3_sac_zip_unpickled_names_the_algorithm_it_holds(tmp_path):
    from stable_baselines3 import SAC

    # (a copy of SMALL: SAC's constructor writes use_sde into the policy_kwargs it is given)
    SAC("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(SMALL), buffer_size=100).save(tmp_path / "sac.zip")
    with pytest.raises(
        ValueError, match=r"sac\.zip: .*SACPolicy, the policy of stable_baselines3\.SAC.*SAC\.load"
    ) as e:
        DDPG.load(tmp_path / "sac.zip", weights_only=False)
    assert "\n" not in str(e.value) and not isinstance(e.value, AttributeError)
    with pytest.raises(NoManifestError):  # the default load does not unpickle it at all
        DDPG.load(tmp_path / "sac.zip")
    # SB3's TD3 zips stay loadable (SB3's DDPG is TD3's class): TD3's policy has DDPG's four networks
    TD3("MlpPolicy", "Pendulum-v1", policy_kwargs=SMALL, buffer_size=100).save(tmp_path / "td3.zip")
    assert DDPG.load(tmp_path / "td3.zip", weights_only=False).critic_target is not None


@pytest.mark.parametrize("cut", [0.25, 0.5, 0.9, 0.99, -1])
def test_a_truncated_model_zip_is_reported_as_truncated(tmp_path, cut):
    """A zip cut short is corrupt, not "without a manifest" (which would send its user to unpickling)."""
    trained(steps=20).save(tmp_path / "m.zip")
    content = (tmp_path / "m.zip").read_bytes()
    (tmp_path / "cut.zip").write_bytes(content[: int(len(content) * cut) if cut > 0 else cut])
    with pytest.raises(ModelFileError, match=r"cut\.zip is corrupt or truncated") as caught:
        DDPG.load(tmp_path / "cut.zip")
    assert not isinstance(caught.value, NoManifestError) and "weights_only=False" not in str(caught.value)
    (tmp_path / "junk.zip").write_bytes(b"not a zip at all" * 100)
    with pytest.raises(ModelFileError, match=r"junk\.zip is corrupt or truncated"):
        DDPG.load(tmp_path / "junk.zip")
