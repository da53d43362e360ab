"""Unit tests of the DDPG algorithm and its options (foundation issue)."""

import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import SMALL, small_model
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_ddpg_ext import DDPG, CnnPolicy, DDPGPolicy, MlpPolicy, MultiInputPolicy
from sb3_ddpg_ext.ddpg import UnsupportedActionSpaceError


def linear_layers(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


# --- construction errors ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tau=0.0), "tau"),
        (dict(tau=1.5), "tau"),
        (dict(learning_rate=-1e-3), "learning_rate"),
        (dict(actor_learning_rate=-1.0), "actor_learning_rate"),
        (dict(critic_learning_rate=lambda p: -p), "critic_learning_rate"),
        (dict(batch_size=0), "batch_size"),
        (dict(buffer_size=0), "buffer_size"),
        (dict(gamma=1.5), "gamma"),
        (dict(learning_starts=-1), "learning_starts"),
        (dict(gradient_steps=-2), "gradient_steps"),
        (dict(critic_weight_decay=-0.1), "critic_weight_decay"),
        (dict(max_grad_norm=0.0), "max_grad_norm"),
        (dict(critic_loss="l1"), "critic_loss"),
        (dict(policy_delay=0), "policy_delay must be at least 1, got 0"),
        (dict(target_policy_noise=-0.2), r"target_policy_noise must be in \[0, 10\], got -0.2"),
        (dict(target_noise_clip=-0.5), r"target_noise_clip must be in \[0, 10\], got -0.5"),
        (dict(target_policy_noise=float("nan")), "target_policy_noise must be a finite number"),
    ],
)
def test_bad_arguments_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        small_model(**kwargs)


def test_bad_argument_types():
    with pytest.raises(TypeError, match="batch_size"):
        small_model(batch_size=32.5)
    with pytest.raises(TypeError, match="learning_rate"):
        small_model(learning_rate="fast")


@pytest.mark.parametrize(
    "name",
    [
        "tau",
        "gamma",
        "critic_weight_decay",
        "max_grad_norm",
        "learning_rate",
        "batch_size",
        "n_steps",
        "policy_delay",
        "target_policy_noise",
        "target_noise_clip",
    ],
)
def test_booleans_are_not_numbers(name):
    with pytest.raises(TypeError, match=name):
        small_model(**{name: True})


@pytest.mark.parametrize(
    "name, value",
    [
        ("tau", np.float32(0.005)),
        ("gamma", np.float32(0.9)),
        ("critic_weight_decay", np.float32(1e-2)),
        ("max_grad_norm", np.float64(0.5)),
        ("learning_rate", np.float32(1e-3)),
        ("actor_learning_rate", np.float32(1e-4)),
        ("critic_learning_rate", np.float16(2e-3)),
        ("batch_size", np.int64(32)),
        ("buffer_size", np.int32(1000)),
        ("learning_starts", np.uint8(10)),
        ("gradient_steps", np.int16(2)),
        ("policy_delay", np.int64(2)),
        ("target_policy_noise", np.float32(0.2)),
        ("target_noise_clip", np.float64(0.3)),
    ],
)
def test_numpy_scalars_become_python_numbers(name, value):
    """NumPy scalars (from a config file or a search) are accepted and reach SB3 as Python numbers."""
    model = small_model(**{name: value})
    assert type(getattr(model, name)) is (float if isinstance(value, np.floating) else int)
    assert getattr(model, name) == value
    if name == "target_noise_clip":
        model.target_policy_noise = 0.1  # (the clip is used with noise only)
    model.learn(30)
    assert model._n_updates > 0
    if name == "learning_rate":
        assert type(model.lr_schedule(1.0)) is float
        assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    if name == "critic_weight_decay":
        assert model.critic.optimizer.param_groups[0]["weight_decay"] == pytest.approx(1e-2)


@pytest.fixture()
def saved(tmp_path):
    """A saved small model, and its path."""
    model = small_model()
    model.learn(20)
    path = tmp_path / "model.zip"
    model.save(path)
    return path


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(gamma=5.0), ValueError, "gamma must be in"),
        (dict(tau=-2.0), ValueError, "tau must be in"),
        (dict(critic_loss="bogus"), ValueError, "critic_loss must be one of"),
        (dict(train_impl="compiled"), ValueError, "train_impl must be one of"),
        (dict(max_grad_norm=0.0), ValueError, "max_grad_norm"),
        (dict(batch_size=0), ValueError, "batch_size"),
        (dict(critic_learning_rate=lambda _: -1.0), ValueError, "critic_learning_rate"),
        (dict(tau=True), TypeError, "tau"),
        (dict(policy_delay=0), ValueError, "policy_delay must be at least 1"),
        (dict(policy_delay=True), TypeError, "policy_delay must be an integer"),
        (dict(target_policy_noise=-1.0), ValueError, r"target_policy_noise must be in \[0, 10\]"),
    ],
)
def test_load_checks_its_keyword_arguments(saved, kwargs, error, match):
    """DDPG.load(path, **kwargs) sets attributes without the constructor: _setup_model runs its checks."""
    with pytest.raises(error, match=match):
        DDPG.load(saved, **kwargs)


def test_load_converts_numpy_scalars(saved):
    loaded = DDPG.load(saved, tau=np.float32(0.25), gamma=np.float64(0.5), batch_size=np.int64(8))
    assert (type(loaded.tau), type(loaded.gamma), type(loaded.batch_size)) == (float, float, int)
    assert (loaded.tau, loaded.gamma, loaded.batch_size) == (0.25, 0.5, 8)


def test_load_checks_the_saved_data(saved, tmp_path):
    """A zip whose data says gamma: 7 (edited by hand, or written by other code) is refused at load, as by the
    constructor."""
    edited = tmp_path / "edited.zip"
    with zipfile.ZipFile(saved) as source, zipfile.ZipFile(edited, "w") as target:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                assert data["gamma"] == 0.99
                data["gamma"] = 7
                content = json.dumps(data).encode()
            target.writestr(item, content)
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\], got 7"):
        DDPG.load(edited, weights_only=False)  # SB3's load of data (the manifest is checked in test_safe_load)
    assert DDPG.load(saved, weights_only=False).gamma == 0.99  # the unedited zip loads


def test_batch_larger_than_buffer_warns():
    # SB3 samples with replacement and its own tests build such models, so this warns rather than fails
    with pytest.warns(UserWarning, match="batch_size=512 is larger than buffer_size=100"):
        small_model(batch_size=512, buffer_size=100)


def test_discrete_action_space_rejected():
    with pytest.raises(ValueError, match=r"continuous.*Box.*Discrete"):
        DDPG("MlpPolicy", IdentityEnv(3))
    # the same error is an AssertionError too, as SB3 raises for an unsupported space
    with pytest.raises(AssertionError, match="Discrete"):
        DDPG("MlpPolicy", "CartPole-v1")
    with pytest.raises(UnsupportedActionSpaceError):
        DDPG("MlpPolicy", IdentityEnv(3))


@pytest.mark.parametrize("train_impl", ["fast", "reference"])
def test_multidimensional_box_actions(train_impl):
    class MatrixActions(gym.Env):
        observation_space = spaces.Box(-1, 1, shape=(3,), dtype=np.float32)
        action_space = spaces.Box(-1, 1, shape=(2, 2), dtype=np.float32)

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            self.t = 0
            return self.observation_space.sample(), {}

        def step(self, action):
            assert action.shape == (2, 2)
            self.t += 1
            return self.observation_space.sample(), -float(np.sum(action**2)), False, self.t >= 10, {}

    model = DDPG(
        "MlpPolicy",
        MatrixActions(),
        learning_starts=20,
        batch_size=16,
        policy_kwargs=SMALL,
        seed=0,
        train_impl=train_impl,
    )
    model.learn(60)
    assert model._n_updates > 0
    assert model.predict(np.zeros(3, dtype=np.float32))[0].shape == (2, 2)
    if train_impl == "fast":
        assert model.fast_path_fallback is None


def test_unbounded_action_space_rejected():
    class Unbounded(IdentityEnvBox):
        def __init__(self):
            super().__init__()
            self.action_space = spaces.Box(-np.inf, np.inf, shape=(1,))

    with pytest.raises(ValueError, match="bounded action space"):
        DDPG("MlpPolicy", Unbounded())


def test_policy_argument_errors():
    with pytest.raises(ValueError, match="n_critics must be at least 1, got 0"):
        small_model(policy_kwargs=dict(net_arch=[8], n_critics=0))
    with pytest.raises(TypeError, match="n_critics must be an integer, got True"):
        small_model(policy_kwargs=dict(net_arch=[8], n_critics=True))
    assert small_model(policy_kwargs=dict(net_arch=[8], n_critics=np.int64(2))).critic.n_critics == 2
    with pytest.raises(ValueError, match="action_layer=3 is out of range"):
        small_model(policy_kwargs=dict(net_arch=[8, 8], critic_action_layer=3))
    with pytest.raises(ValueError, match="output_layer_init"):
        small_model(policy_kwargs=dict(net_arch=[8], output_layer_init=-1.0))


# --- networks -----------------------------------------------------------------------------------------------------


def test_policy_aliases_and_shapes():
    assert DDPG.policy_aliases == {"MlpPolicy": MlpPolicy, "CnnPolicy": CnnPolicy, "MultiInputPolicy": MultiInputPolicy}
    model = small_model()
    assert isinstance(model.policy, DDPGPolicy)
    obs = th.zeros(5, 3)
    actions = model.actor(obs)
    assert actions.shape == (5, 1)
    assert th.all(actions.abs() <= 1)
    (q,) = model.critic(obs, actions)
    assert q.shape == (5, 1)
    assert model.critic.q1_forward(obs, actions).shape == (5, 1)
    # SB3's default architecture when nothing is given
    default = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=10)
    assert [layer.out_features for layer in linear_layers(default.actor)] == [400, 300, 1]


@pytest.mark.parametrize("action_layer, first_in, second_in", [(0, 3 + 1, 32), (1, 3, 32 + 1), (2, 3, 32)])
def test_critic_action_layer(action_layer, first_in, second_in):
    model = small_model(policy_kwargs=dict(net_arch=[32, 24], critic_action_layer=action_layer))
    layers = linear_layers(model.critic)
    assert layers[0].in_features == first_in
    assert layers[1].in_features == second_in
    if action_layer == 2:
        assert layers[2].in_features == 24 + 1  # action joins at the output layer
    # the action really changes Q in every case
    obs = th.randn(4, 3)
    a1, a2 = th.full((4, 1), -1.0), th.full((4, 1), 1.0)
    assert not th.allclose(model.critic.q1_forward(obs, a1), model.critic.q1_forward(obs, a2))


def test_output_layer_init_and_layer_norm():
    model = small_model(policy_kwargs=dict(net_arch=[32, 32], output_layer_init=3e-3, layer_norm=True))
    for net in (model.actor, model.critic):
        out = linear_layers(net)[-1]
        assert out.weight.abs().max() <= 3e-3 and out.bias.abs().max() <= 3e-3
        assert sum(isinstance(m, nn.LayerNorm) for m in net.modules()) == 2
    # default: PyTorch's init, which is far wider than 3e-3 for a 32-wide layer
    default = small_model(policy_kwargs=dict(net_arch=[32, 32]))
    assert linear_layers(default.actor)[-1].weight.abs().max() > 3e-3
    assert not any(isinstance(m, nn.LayerNorm) for m in default.policy.modules())


def test_targets_start_equal_and_are_frozen():
    model = small_model()
    for net, target in ((model.actor, model.actor_target), (model.critic, model.critic_target)):
        for p, tp in zip(net.parameters(), target.parameters()):
            assert th.equal(p, tp)
            assert not tp.requires_grad
        assert not target.training


# --- optimisers ---------------------------------------------------------------------------------------------------


def test_separate_learning_rates_and_weight_decay():
    model = small_model(actor_learning_rate=1e-4, critic_learning_rate=2e-3, critic_weight_decay=1e-2)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(2e-3)
    assert all(g["weight_decay"] == 1e-2 for g in model.critic.optimizer.param_groups)
    assert all(g["weight_decay"] == 0 for g in model.actor.optimizer.param_groups)
    model.learn(30)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(2e-3)


def test_learning_rate_schedules_follow_progress():
    model = small_model(actor_learning_rate=lambda p: 1e-3 * p, critic_learning_rate=lambda p: 5e-4 + 0 * p)
    model.learn(100)
    # progress_remaining is close to 0 at the end of learn
    assert model.actor.optimizer.param_groups[0]["lr"] < 5e-5
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(5e-4)


def test_default_learning_rate_used_for_both():
    model = small_model(learning_rate=7e-4)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(7e-4)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(7e-4)


def fill_buffer(model: DDPG, n: int = 64) -> None:
    model.learn(n)  # learning_starts > n: only collects


def test_actor_step_puts_no_gradient_into_critic():
    """The reference update (the fast path forms no critic gradient in the actor's step at all, see test_fast_path)."""
    model = small_model(learning_starts=1000, train_impl="reference")
    fill_buffer(model)
    snapshots = {}
    critic_step = model.critic.optimizer.step

    def recording_step(*args, **kwargs):
        snapshots["grads"] = [p.grad.clone() for p in model.critic.parameters()]
        return critic_step(*args, **kwargs)

    model.critic.optimizer.step = recording_step
    model._logger = configure(None, [""])
    model.train(gradient_steps=1, batch_size=32)
    # The critic's gradients are exactly what its own loss produced: the actor step added nothing
    for p, g in zip(model.critic.parameters(), snapshots["grads"]):
        assert th.equal(p.grad, g)
    assert all(p.requires_grad for p in model.critic.parameters())  # unfrozen again after the actor step
    assert all(p.grad is not None for p in model.actor.parameters())


@pytest.mark.parametrize("train_impl", ["fast", "reference"])
def test_gradient_clipping(train_impl):
    """After train(), p.grad holds the last step's gradients: clipped to max_grad_norm, for actor and critic."""
    norms = {}
    for max_grad_norm in (None, 1e-3):
        model = small_model(learning_starts=1000, max_grad_norm=max_grad_norm, train_impl=train_impl)
        fill_buffer(model)
        model._logger = configure(None, [""])
        np.random.seed(0)
        model.train(gradient_steps=1, batch_size=32)
        assert (model._fast_update is not None) == (train_impl == "fast")
        for name in ("actor", "critic"):
            norms[name, max_grad_norm] = th.nn.utils.get_total_norm([p.grad for p in getattr(model, name).parameters()])
    for name in ("actor", "critic"):
        assert norms[name, None] > 1e-2  # far above the limit unclipped, so the limit was applied
        assert norms[name, 1e-3] == pytest.approx(1e-3, rel=1e-3)


@pytest.mark.parametrize("loss", ["mse", "huber"])
def test_critic_loss_kinds(loss):
    model = small_model(critic_loss=loss)
    big = th.tensor([[0.0], [10.0]])
    zero = th.zeros(2, 1)
    expected = 50.0 if loss == "mse" else (10.0 - 0.5) / 2
    assert model._critic_loss_fn(big, zero).item() == pytest.approx(expected)


@pytest.mark.parametrize("train_impl", ["fast", "reference"])
def test_soft_update_uses_tau(train_impl):
    model = small_model(learning_starts=1000, tau=0.25, train_impl=train_impl)
    fill_buffer(model)
    pairs = ((model.actor, model.actor_target), (model.critic, model.critic_target))
    before = [[p.clone() for p in target.parameters()] for _, target in pairs]
    model._logger = configure(None, [""])
    model.train(gradient_steps=1, batch_size=32)
    for (net, target), target_before in zip(pairs, before):
        for p, tp, tp0 in zip(net.parameters(), target.parameters(), target_before, strict=True):
            assert not th.equal(tp, tp0)  # the targets moved...
            assert th.allclose(tp, 0.75 * tp0 + 0.25 * p, atol=1e-6)  # ...a quarter of the way to the trained net


# --- Bellman targets ----------------------------------------------------------------------------------------------


def test_replay_buffer_done_flags_terminal_vs_truncated():
    """SB3's buffer records a time-limit truncation as not done, so DDPG bootstraps past it."""
    obs_space, act_space = spaces.Box(-1, 1, (2,)), spaces.Box(-1, 1, (1,))
    buffer = ReplayBuffer(10, obs_space, act_space, n_envs=1)
    obs = np.zeros((1, 2), dtype=np.float32)
    act = np.zeros((1, 1), dtype=np.float32)
    buffer.add(obs, obs, act, np.array([1.0]), np.array([True]), [{"TimeLimit.truncated": False}])
    buffer.add(obs, obs, act, np.array([1.0]), np.array([True]), [{"TimeLimit.truncated": True}])
    data = buffer._get_samples(np.array([0, 1]))
    assert data.dones.flatten().tolist() == [1.0, 0.0]


def test_bellman_target_terminal_vs_truncated():
    model = small_model(gamma=0.9, learning_starts=1000)
    # A target critic that returns 5 everywhere
    for layer in linear_layers(model.critic_target):
        nn.init.zeros_(layer.weight)
        nn.init.zeros_(layer.bias)
    linear_layers(model.critic_target)[-1].bias.data.fill_(5.0)
    obs_space, act_space = model.observation_space, model.action_space
    buffer = ReplayBuffer(10, obs_space, act_space, n_envs=1)
    o = np.zeros((1, 3), dtype=np.float32)
    a = np.zeros((1, 1), dtype=np.float32)
    buffer.add(o, o, a, np.array([1.0]), np.array([True]), [{"TimeLimit.truncated": False}])  # terminal
    buffer.add(o, o, a, np.array([1.0]), np.array([True]), [{"TimeLimit.truncated": True}])  # truncated
    buffer.add(o, o, a, np.array([1.0]), np.array([False]), [{}])  # ordinary step
    data = buffer._get_samples(np.array([0, 1, 2]))
    target = model.compute_target_q(data)
    assert not target.requires_grad
    assert target.flatten().tolist() == pytest.approx([1.0, 1.0 + 0.9 * 5.0, 1.0 + 0.9 * 5.0])


# --- training and logging -----------------------------------------------------------------------------------------


def test_logged_keys(tmp_path):
    model = small_model()
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(400, log_interval=1)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("train/actor_loss", "train/critic_loss", "train/n_updates", "train/q_mean", "train/learning_rate"):
        assert key in header


def test_n_updates_counts_gradient_steps():
    model = small_model(learning_starts=50, train_freq=4, gradient_steps=3)
    model.learn(250)
    assert model._n_updates == pytest.approx(3 * (250 - 50) / 4, abs=6)


def test_n_steps_returns():
    model = small_model(n_steps=3, gamma=0.9)
    model.learn(100)
    assert model._n_updates > 0
    buffer = model.replay_buffer
    assert isinstance(buffer, NStepReplayBuffer) and buffer.n_steps == 3 and buffer.gamma == 0.9
    # Pendulum never terminates: apart from the newest transitions, every target bootstraps after 3 rewards
    np.random.seed(0)
    discounts = buffer.sample(64).discounts.flatten().numpy()
    assert np.mean(np.isclose(discounts, 0.9**3)) > 0.9


def test_batch_norm_running_stats_copied():
    class BNExtractor(nn.Module):
        def __init__(self, observation_space, features_dim=8):
            super().__init__()
            self.features_dim = features_dim
            self.net = nn.Sequential(nn.Linear(observation_space.shape[0], features_dim), nn.BatchNorm1d(features_dim))

        def forward(self, obs):
            return self.net(obs)

    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class Extractor(BaseFeaturesExtractor):
        def __init__(self, observation_space):
            super().__init__(observation_space, 8)
            self.net = BNExtractor(observation_space).net

        def forward(self, obs):
            return self.net(obs)

    model = small_model(learning_starts=1000, policy_kwargs=dict(net_arch=[8], features_extractor_class=Extractor))
    fill_buffer(model)
    model._logger = configure(None, [""])
    model.train(gradient_steps=2, batch_size=32)
    assert model._fast_update is None  # batch norm: the reference update
    for net, target in ((model.actor, model.actor_target), (model.critic, model.critic_target)):
        bn, bn_target = net.features_extractor.net[1], target.features_extractor.net[1]
        assert bn.num_batches_tracked.item() > 0
        assert not th.equal(bn.running_mean, th.zeros_like(bn.running_mean))  # updated by training...
        assert th.equal(bn.running_mean, bn_target.running_mean)  # ...and copied, not averaged
        assert th.equal(bn.running_var, bn_target.running_var)


def test_share_features_extractor():
    class LinearExtractor(BaseFeaturesExtractor):  # with parameters, unlike MlpPolicy's FlattenExtractor
        def __init__(self, observation_space):
            super().__init__(observation_space, 8)
            self.linear = nn.Linear(observation_space.shape[0], 8)

        def forward(self, obs):
            return th.relu(self.linear(obs))

    policy_kwargs = dict(net_arch=[16], share_features_extractor=True, features_extractor_class=LinearExtractor)
    model = small_model(policy_kwargs=policy_kwargs)
    extractor = model.actor.features_extractor
    assert model.critic.features_extractor is extractor
    extractor_params = {id(p) for p in extractor.parameters()}
    critic_opt_params = {id(p) for g in model.critic.optimizer.param_groups for p in g["params"]}
    actor_opt_params = {id(p) for g in model.actor.optimizer.param_groups for p in g["params"]}
    assert len(extractor_params) == 2 and extractor_params <= actor_opt_params  # the actor trains it...
    assert not extractor_params & critic_opt_params  # ...the critic does not
    before = [p.clone() for p in extractor.parameters()]
    model.learn(60)
    assert model._n_updates > 0
    assert all(not th.equal(p, p0) for p, p0 in zip(extractor.parameters(), before))


def test_reproducible_with_seed():
    def run():
        model = small_model(seed=3, action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)))
        model.learn(80)
        return th.cat([p.flatten() for p in model.actor.parameters()])

    assert th.equal(run(), run())


def test_predict_rescales_to_action_space():
    """The actor acts in [-1, 1]; predict() maps that onto the env's bounds (here [0.5, 3], not symmetric)."""
    env = make_vec_env(
        "Pendulum-v1", n_envs=1, seed=0, wrapper_class=gym.wrappers.RescaleAction,
        wrapper_kwargs=dict(min_action=0.5, max_action=3.0),
    )  # fmt: skip
    model = DDPG("MlpPolicy", env, policy_kwargs=SMALL, seed=0)
    obs = np.random.default_rng(0).uniform(-1, 1, size=(16, 3)).astype(np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (16, 1)
    with th.no_grad():
        scaled = model.actor(th.as_tensor(obs)).numpy()
    np.testing.assert_allclose(action, 0.5 + (scaled + 1) / 2 * 2.5, rtol=1e-6)
    assert np.all((action >= 0.5) & (action <= 3.0))


def test_release_0_1_names_still_importable_from_ddpg():
    from sb3_ddpg_ext import ddpg
    from sb3_ddpg_ext.common import constants

    assert ddpg.CRITIC_LOSSES is constants.CRITIC_LOSSES and ddpg.TRAIN_IMPLS is constants.TRAIN_IMPLS
    assert issubclass(ddpg.UnsupportedActionSpaceError, ValueError)
