"""Drop-in tests: the same user code runs with ``stable_baselines3.DDPG`` and ``sb3_ddpg_ext.DDPG``."""

import inspect

import numpy as np
import pytest
import stable_baselines3
import torch as th
from stable_baselines3.common.callbacks import (
    CallbackList,
    CheckpointCallback,
    EvalCallback,
    StopTrainingOnMaxEpisodes,
)
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

import sb3_ddpg_ext

BOTH = [stable_baselines3.DDPG, sb3_ddpg_ext.DDPG]


def test_accepts_every_sb3_ddpg_argument_in_the_same_order():
    ours = inspect.signature(sb3_ddpg_ext.DDPG.__init__).parameters
    theirs = inspect.signature(stable_baselines3.DDPG.__init__).parameters
    positional = [n for n, p in ours.items() if p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD]
    assert positional == list(theirs), "positional arguments must match SB3's DDPG exactly"
    for name, param in theirs.items():
        assert ours[name].default == param.default, name
    learn_ours = inspect.signature(sb3_ddpg_ext.DDPG.learn).parameters
    learn_theirs = inspect.signature(stable_baselines3.DDPG.learn).parameters
    assert {n: p.default for n, p in learn_ours.items()} == {n: p.default for n, p in learn_theirs.items()}


def user_script(algo, tmp_path):
    """Typical SB3 user code, written once and run with either class."""
    env = make_vec_env("Pendulum-v1", n_envs=1, seed=0)
    noise = OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.2 * np.ones(1))
    model = algo(
        "MlpPolicy",
        env,
        1e-3,  # learning_rate, positionally as SB3 users may
        10_000,  # buffer_size
        50,  # learning_starts
        32,  # batch_size
        0.01,  # tau
        0.98,  # gamma
        (1, "step"),
        1,
        action_noise=noise,
        optimize_memory_usage=False,
        policy_kwargs=dict(net_arch=dict(pi=[16], qf=[16, 16])),
        verbose=0,
        seed=0,
        device="auto",
    )
    eval_env = make_vec_env("Pendulum-v1", n_envs=1, seed=1)
    callbacks = CallbackList(
        [
            CheckpointCallback(save_freq=100, save_path=str(tmp_path / "ckpt"), save_replay_buffer=True),
            EvalCallback(eval_env, eval_freq=100, n_eval_episodes=1, log_path=str(tmp_path / "eval")),
            StopTrainingOnMaxEpisodes(max_episodes=100),
        ]
    )
    model.learn(total_timesteps=300, callback=callbacks, log_interval=1, tb_log_name="run", progress_bar=False)
    obs = env.reset()
    action, state = model.predict(obs, deterministic=True)
    assert action.shape == (1, 1) and state is None

    path = tmp_path / "model.zip"
    model.save(path)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    loaded = algo.load(path, env=env)
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert loaded.replay_buffer.size() == model.replay_buffer.size()
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], action)

    params = model.get_parameters()
    assert set(params) == {"policy", "actor.optimizer", "critic.optimizer"}
    loaded.set_parameters(params, exact_match=True)
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == 400
    assert (tmp_path / "eval" / "evaluations.npz").exists()
    assert any((tmp_path / "ckpt").iterdir())
    return model


@pytest.mark.parametrize("algo", BOTH, ids=["sb3", "ours"])
def test_same_user_code_runs(algo, tmp_path):
    model = user_script(algo, tmp_path)
    assert model.actor is model.policy.actor
    assert model.critic is model.policy.critic
    assert model.actor_target is model.policy.actor_target
    assert model.critic_target is model.policy.critic_target
    # critic(obs, act) is a tuple of Q-values, q1_forward the tensor, in both
    obs, act = th.zeros(2, 3), th.zeros(2, 1)
    assert isinstance(model.critic(obs, act), tuple) and len(model.critic(obs, act)) == 1
    assert model.critic.q1_forward(obs, act).shape == (2, 1)


def assert_same_training_state(a, b) -> None:
    """Bit for bit the same parameters (targets included) and optimizer states (steps, moments, hyperparameters)."""
    state_a, state_b = a.policy.state_dict(), b.policy.state_dict()
    assert state_a.keys() == state_b.keys()
    for name in state_a:
        assert th.equal(state_a[name], state_b[name]), name
    for opt_a, opt_b in ((a.actor.optimizer, b.actor.optimizer), (a.critic.optimizer, b.critic.optimizer)):
        dict_a, dict_b = opt_a.state_dict(), opt_b.state_dict()
        assert dict_a["param_groups"] == dict_b["param_groups"]
        assert dict_a["state"].keys() == dict_b["state"].keys() and dict_a["state"]
        for key, entry in dict_a["state"].items():
            assert entry.keys() == dict_b["state"][key].keys()
            for name, value in entry.items():
                assert th.equal(th.as_tensor(value), th.as_tensor(dict_b["state"][key][name])), (key, name)


@pytest.mark.parametrize("algo", BOTH, ids=["sb3", "ours"])
def test_predict_identical_after_save_load(algo, tmp_path):
    model = algo("MlpPolicy", "Pendulum-v1", learning_starts=20, policy_kwargs=dict(net_arch=[16]), seed=2)
    model.learn(120)
    model.save(tmp_path / "m")
    loaded = algo.load(tmp_path / "m.zip")
    obs = np.random.default_rng(0).uniform(-1, 1, size=(32, 3)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs)[0], loaded.predict(obs)[0])
    assert_same_training_state(model, loaded)
    # optimiser state came back too: one more update from both, on the same batches, gives identical models
    loaded.replay_buffer = model.replay_buffer  # not saved with the model
    before = [p.clone() for p in model.policy.parameters()]
    for m in (model, loaded):
        m.set_logger(configure(None, [""]))
        np.random.seed(7)  # the batch indices
        th.manual_seed(7)  # SB3's DDPG (TD3) draws its (zero) target policy noise
        m.train(gradient_steps=2, batch_size=32)
    assert loaded._n_updates == model._n_updates
    assert all(not th.equal(p, p0) for p, p0 in zip(model.policy.parameters(), before))  # the update did change them
    assert_same_training_state(model, loaded)


def test_our_extra_options_survive_save_load(tmp_path):
    model = sb3_ddpg_ext.DDPG(
        "MlpPolicy",
        "Pendulum-v1",
        actor_learning_rate=1e-4,
        critic_learning_rate=2e-3,  # not the default learning_rate (1e-3), so that losing it would show
        critic_weight_decay=1e-2,
        max_grad_norm=5.0,
        critic_loss="huber",
        policy_kwargs=dict(net_arch=[16, 16], critic_action_layer=1, layer_norm=True, output_layer_init=3e-3),
        action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)),
        learning_starts=10,
        seed=0,
    )
    model.learn(30)
    model.save(tmp_path / "m")
    loaded = sb3_ddpg_ext.DDPG.load(tmp_path / "m.zip")
    assert loaded.critic_weight_decay == 1e-2 and loaded.max_grad_norm == 5.0 and loaded.critic_loss == "huber"
    assert loaded.critic.optimizer.param_groups[0]["weight_decay"] == 1e-2
    assert loaded.critic.action_layer == 1 and loaded.policy.layer_norm
    # output_layer_init only initialises: what survives is the policy_kwargs (the weights are the trained ones)
    assert loaded.policy_kwargs["output_layer_init"] == 3e-3
    assert isinstance(loaded.action_noise, NormalActionNoise)
    loaded.set_env(make_vec_env("Pendulum-v1", n_envs=1))
    loaded.learn(20, reset_num_timesteps=False)
    # after learning, the rates come from the loaded schedules (the optimizers' saved rates no longer count)
    assert loaded._n_updates > model._n_updates
    assert loaded.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert loaded.critic.optimizer.param_groups[0]["lr"] == pytest.approx(2e-3)


# ----- SB3's own DDPG tests with our class (tests/sb3_upstream, issue 28) ---------------------------------------------
#: What SB3 2.9.2's seven test files hold parametrised with DDPG (test_save_load, test_her, test_dict_env, test_spaces,
#: test_run, test_callbacks, test_identity): 33 cases, 3 of which SB3 skips itself (gSDE: SAC's only)
UPSTREAM_DDPG_CASES = 33

_PROBE = """
import json, sys
import pytest

class Probe:
    def pytest_collection_finish(self, session):
        import sb3_ddpg_ext
        self.ours = [item.nodeid for item in session.items
                     if any(value is sb3_ddpg_ext.DDPG for value in item.callspec.params.values())]
        self.all = [item.nodeid for item in session.items]

probe = Probe()
status = pytest.main(["--collect-only", "-q", "-p", "no:xdist", "-p", "no:cacheprovider", sys.argv[1]], plugins=[probe])
import sb3_ddpg_ext, stable_baselines3
print("PROBE" + json.dumps({"status": int(status), "ours": probe.ours, "all": probe.all,
                            "restored": stable_baselines3.DDPG is not sb3_ddpg_ext.DDPG}))
"""


def test_sb3s_own_ddpg_tests_run_with_our_class_and_leave_sb3s_in_place():
    """Every case tests/sb3_upstream keeps is SB3's DDPG case with our class in it, all 33 of them; SB3's DDPG is SB3's
    again once they are imported (the rest of the suite, this file included, compares the two)."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    if stable_baselines3.__version__ != "2.9.2":
        pytest.skip("tests/sb3_upstream holds SB3 2.9.2's tests")
    assert stable_baselines3.DDPG is not sb3_ddpg_ext.DDPG and BOTH[0].__module__ == "stable_baselines3.ddpg.ddpg"
    upstream = Path(__file__).parent / "sb3_upstream"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, "-c", _PROBE, str(upstream)], capture_output=True, text=True, env=env, timeout=300
    )
    line = next((line for line in result.stdout.splitlines() if line.startswith("PROBE")), None)
    assert line is not None, result.stdout[-2000:] + result.stderr[-2000:]
    probe = json.loads(line[len("PROBE") :])
    assert probe["status"] == 0 and probe["restored"]
    assert len(probe["ours"]) == len(probe["all"]) == UPSTREAM_DDPG_CASES, probe["all"]
    files = {nodeid.split("::")[0].rsplit("/", 1)[-1] for nodeid in probe["ours"]}
    assert files == {
        f"test_{name}.py" for name in ("save_load", "her", "dict_env", "spaces", "run", "callbacks", "identity")
    }


# --- the same seed, the same run ------------------------------------------------------------------------------------


def _weights(model) -> th.Tensor:
    return th.cat([p.detach().flatten() for p in model.policy.parameters()])


def _goal_env():
    from stable_baselines3.common.envs import BitFlippingEnv

    return BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)


SAME_SEED_CASES = {
    "ddpg": (stable_baselines3.DDPG, lambda: "Pendulum-v1", {}, {}),
    "ou-noise-two-envs": (
        stable_baselines3.DDPG,
        lambda: make_vec_env("Pendulum-v1", n_envs=2, seed=0),
        {"action_noise": lambda: OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.2 * np.ones(1))},
        {},
    ),
    "her-dict-obs": (
        stable_baselines3.DDPG,
        _goal_env,
        {
            "policy": "MultiInputPolicy",
            "replay_buffer_class": stable_baselines3.HerReplayBuffer,
            "replay_buffer_kwargs": {"n_sampled_goal": 2},
            "action_noise": lambda: NormalActionNoise(np.zeros(4), 0.1 * np.ones(4)),
        },
        {},
    ),
    # TD3's three changes as our options against SB3's TD3 itself
    "td3": (
        stable_baselines3.TD3,
        lambda: "Pendulum-v1",
        {"action_noise": lambda: NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))},
        {"policy_delay": 2, "target_policy_noise": 0.2, "target_noise_clip": 0.5, "n_critics": 2},
    ),
}


def _same_seed_run(algo, env_fn, shared, ours_only, steps=200, **extra):
    kwargs = {"policy": "MlpPolicy", "learning_starts": 100, "batch_size": 32, "seed": 0, **extra}
    kwargs.update({k: (v() if callable(v) and k == "action_noise" else v) for k, v in shared.items()})
    net_arch = {"net_arch": [32, 32]}
    if algo is sb3_ddpg_ext.DDPG:
        n_critics = ours_only.get("n_critics")
        kwargs.update({k: v for k, v in ours_only.items() if k != "n_critics"})
        if n_critics is not None:
            net_arch["n_critics"] = n_critics
    model = algo(env=env_fn(), policy_kwargs=net_arch, **kwargs)
    initial = _weights(model)
    model.learn(steps)
    return initial, _weights(model), model.replay_buffer


@pytest.mark.parametrize("case", list(SAME_SEED_CASES))
def test_a_seed_gives_sb3s_run_bit_for_bit_with_the_reference_update(case):
    # Our DDPG draws its initial weights in SB3's order and, with train_impl="reference", updates as SB3 does:
    # the same seed gives the same initial weights, the same transitions and the same trained weights, exactly
    theirs_class, env_fn, shared, ours_only = SAME_SEED_CASES[case]
    ours = _same_seed_run(sb3_ddpg_ext.DDPG, env_fn, shared, ours_only, train_impl="reference")
    theirs = _same_seed_run(theirs_class, env_fn, shared, ours_only)
    assert th.equal(ours[0], theirs[0]), "initial weights differ"
    buffers = ours[2], theirs[2]
    if isinstance(buffers[0].observations, dict):
        for key in buffers[0].observations:
            np.testing.assert_array_equal(buffers[0].observations[key], buffers[1].observations[key])
    else:
        np.testing.assert_array_equal(buffers[0].observations, buffers[1].observations)
    np.testing.assert_array_equal(buffers[0].actions, buffers[1].actions)
    assert th.equal(ours[1], theirs[1]), "trained weights differ"


@pytest.mark.parametrize("net_arch", [None, [32, 32]])
def test_a_seed_gives_sb3s_initial_weights_and_the_fast_update_its_steps_to_float_tolerance(net_arch):
    # The fast update (the default) computes the same numbers to float rounding: a few updates stay within 1e-5
    # (over hundreds of updates the rounding grows, as between any two BLAS builds, and the runs part)
    runs = []
    for algo in BOTH:
        kwargs = {} if net_arch is None else {"policy_kwargs": {"net_arch": net_arch}}
        model = algo("MlpPolicy", "Pendulum-v1", learning_starts=100, batch_size=32, seed=0, **kwargs)
        initial = _weights(model)
        model.learn(110)
        runs.append((initial, _weights(model), model))
    (ours_initial, ours_trained, ours), (sb3_initial, sb3_trained, _) = runs[1], runs[0]
    assert ours.fast_path_fallback is None and ours._fast_update is not None  # the fast path ran
    assert th.equal(ours_initial, sb3_initial)
    assert not th.equal(ours_trained, ours_initial)
    th.testing.assert_close(ours_trained, sb3_trained, rtol=0, atol=1e-5)


@pytest.mark.parametrize("share", [False, True])
def test_a_seed_gives_sb3s_initial_cnn_policy(share):
    from stable_baselines3.common.envs import FakeImageEnv

    weights = []
    for algo in BOTH:
        env = FakeImageEnv(screen_height=40, screen_width=40, n_channels=1, discrete=False)
        kwargs = {"share_features_extractor": share, "net_arch": [8]}
        weights.append(_weights(algo("CnnPolicy", env, buffer_size=100, batch_size=16, seed=0, policy_kwargs=kwargs)))
    assert weights[0].shape == weights[1].shape and th.equal(weights[0], weights[1])
