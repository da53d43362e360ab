"""
The fast DDPG update behind :meth:`sb3_ddpg_ext.DDPG.train` (``train_impl="fast"``, the default).

It is the update of ``DDPG._train_reference`` (Bellman target from the target networks, critic regression, actor
ascent on ``Q(s, mu(s))`` with the critic held fixed, soft target updates) for the common case where actor and
critic are plain MLPs (``nn.Linear`` followed by ``ReLU`` or ``Tanh``) on flat observations. There PyTorch's eager
autograd and ``torch.optim`` spend more time on bookkeeping than on arithmetic, so this module does without them:

* the forward and backward passes are written out: per layer one ``addmm`` forward, one ``mm`` for the weight
  gradient (the transposed product for a layer with a handful of inputs), one ``sum`` for the bias gradient and one
  ``mm`` for the input gradient, and the activation's backward in place; no autograd graph. The actor's loss is
  back-propagated through the critic to the action columns only: no gradient of the critic's weights is ever formed
  in the actor's step;
* each network's parameters live in one flat buffer (every ``nn.Parameter`` becomes a view of it, ``p.grad`` a view
  of a flat gradient buffer, the optimizer's ``exp_avg``/``exp_avg_sq``/``step`` views of flat state buffers), so
  Adam runs as one call of PyTorch's fused kernel per network and each soft update as one ``lerp_``, instead of
  several passes per parameter tensor;
* a batch is gathered straight from a plain ``ReplayBuffer``'s arrays into preallocated tensors, drawing the indices
  with the same ``np.random`` calls as ``ReplayBuffer.sample``;
* the logged values are computed and read once per ``train()`` call, not three times per gradient step;
* small networks train on one thread (see :data:`SINGLE_THREAD_MFLOP`);
* actions during collection come from the same forward pass (:meth:`FastMLPUpdate.sample_action`) instead of
  ``policy.predict``.

**Same algorithm, same numbers to float tolerance.** The update is the reference's, term for term, but some kernels
differ (the fused Adam kernel instead of the single-tensor formula, ``lerp_`` instead of ``mul_``/``add``, a
transposed product), so the last bits of the results do: the tests check losses, parameters and optimizer state
after a dozen updates to within 1e-5 (measured: 3e-7), a whole ``learn()`` with several envs, and learning curves
over seeds. Earlier versions kept the reference's exact bits, at the price of those kernels.

The optimizers stay the user's ``actor.optimizer`` and ``critic.optimizer`` (``th.optim.Adam`` or ``AdamW``): their
``param_groups`` give the learning rate, betas, eps and weight decay at each call, their ``state`` holds the moments
(as views), so ``state_dict()``, saving and loading, and switching to the reference path at any time keep working.

:func:`unsupported_reason` tells when this path cannot be used; ``DDPG.train`` then runs the reference update.
"""

from __future__ import annotations

import functools
import operator
from typing import TYPE_CHECKING, NamedTuple, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim, is_image_space
from stable_baselines3.common.torch_layers import CombinedExtractor, FlattenExtractor
from torch import nn
from torch.nn import functional as F
from torch.optim import optimizer as _optim_module

from sb3_ddpg_ext.policies import Actor, Critic, DDPGPolicy

if TYPE_CHECKING:  # pragma: no cover
    from sb3_ddpg_ext.ddpg import DDPG

_ACTIVATIONS: dict[type[nn.Module], str] = {nn.ReLU: "relu", nn.Tanh: "tanh"}
# The backward formulas autograd itself uses for relu and tanh, taking the layer's output
_threshold_backward = th.ops.aten.threshold_backward.grad_input
_tanh_backward = th.ops.aten.tanh_backward.grad_input
# Below this many matmul MFLOP per update, train on one thread (see FastMLPUpdate.train)
SINGLE_THREAD_MFLOP = 40.0
# Up to this many inputs, a layer's weight gradient is computed as the transposed product (see _backward)
_NARROW = 16
_GRAD = operator.attrgetter("grad")
_EXP_AVG = operator.methodcaller("get", "exp_avg")  # an entry without one reads as None, not as a KeyError
# The policy's networks, in the order of FastMLPUpdate.nets
_NETS = ("actor", "critic", "actor_target", "critic_target")


class Batch(NamedTuple):
    """A minibatch as the update consumes it: features, not raw observations."""

    features: th.Tensor  # (batch, features_dim), float
    actions: th.Tensor  # (batch, action_dim), scaled to [-1, 1]
    next_features: th.Tensor  # (batch, features_dim)
    rewards: th.Tensor  # (batch, 1)
    bootstrap: th.Tensor  # (batch, 1): (1 - done) * discount, the factor of Q'(s', mu'(s')) in the target


# --------------------------------------------------------------------------------------------------------------------
# When the fast path applies
# --------------------------------------------------------------------------------------------------------------------


def _mlp_layers(modules: list[nn.Module]) -> list[tuple[nn.Linear, str | None]] | None:
    """``[(linear, activation name or None), ...]`` for ``Linear [act] Linear [act] ...``; None for anything else."""
    layers: list[tuple[nn.Linear, str | None]] = []
    for module in modules:
        if module._forward_hooks or module._forward_pre_hooks:
            return None
        if type(module) is nn.Linear and module.bias is not None:
            layers.append((module, None))
        elif type(module) in _ACTIVATIONS and layers and layers[-1][1] is None:
            layers[-1] = (layers[-1][0], _ACTIVATIONS[type(module)])
        else:
            return None
    return layers


def _features_reason(policy_part: BaseModel) -> str | None:
    """Why the features extractor of an actor or critic is not a parameter-free flatten (None if it is)."""
    extractor = policy_part.features_extractor
    space = policy_part.observation_space
    subspaces: dict[str, spaces.Space]
    if type(extractor) is FlattenExtractor:
        subspaces = {"": space}
    elif type(extractor) is CombinedExtractor and isinstance(space, spaces.Dict):
        if any(type(sub) is not nn.Flatten for sub in extractor.extractors.values()):
            return "a CombinedExtractor with a CNN part"
        subspaces = dict(space.spaces)
    else:
        return f"features extractor {type(extractor).__name__} (only FlattenExtractor and flat CombinedExtractor)"
    for sub in subspaces.values():
        if not isinstance(sub, (spaces.Box, spaces.MultiBinary)):  # both are only cast to float and flattened
            return f"observation space {sub} (only Box, MultiBinary and Dicts of them)"
        if is_image_space(sub, check_channels=False) and policy_part.normalize_images:
            return "image observations"
    return None


def _optimizer_reason(optimizer: th.optim.Optimizer) -> str | None:
    """Why ``optimizer``'s step cannot be run on flat buffers with the same formula (None if it can)."""
    if type(optimizer) not in (th.optim.Adam, th.optim.AdamW):
        return f"optimizer {type(optimizer).__name__} (only torch.optim.Adam and AdamW)"
    if "step" in vars(optimizer) or optimizer._optimizer_step_pre_hooks or optimizer._optimizer_step_post_hooks:
        return "the optimizer's step is wrapped or hooked"
    if getattr(_optim_module, "_global_optimizer_pre_hooks", None) or getattr(
        _optim_module, "_global_optimizer_post_hooks", None
    ):
        return "global optimizer hooks are registered"
    if len(optimizer.param_groups) != 1:
        return "the optimizer has several parameter groups"
    group = optimizer.param_groups[0]
    if group["amsgrad"] or group["maximize"] or group["differentiable"] or group.get("capturable", False):
        return "amsgrad, maximize, differentiable or capturable Adam"
    if isinstance(group["lr"], th.Tensor) or isinstance(group["betas"][0], th.Tensor):
        return "tensor learning rate or betas"
    return None


def unsupported_reason(model: DDPG) -> str | None:
    """
    Why the fast update cannot train ``model``, or None when it can.

    The fast path needs: actor and critic made of ``nn.Linear`` with ``ReLU``/``Tanh`` activations (no LayerNorm, no
    batch norm, no other modules, no hooks), a features extractor that only flattens (``FlattenExtractor``, or
    ``CombinedExtractor`` over Box and MultiBinary spaces that are not images), ``th.optim.Adam``/``AdamW``
    optimizers with one parameter group, no amsgrad/maximize/differentiable/capturable, a float learning
    rate and an unwrapped ``step``, float32 parameters, and the CPU. Everything else is trained by the reference
    path.

    :param model: the DDPG model
    :return: a short reason, or None
    """
    policy = model.policy
    for name in ("actor", "actor_target", "critic", "critic_target"):
        part = getattr(policy, name)
        cls, base = type(part), Actor if name.startswith("actor") else Critic
        if not isinstance(part, base) or cls.extract_features is not BaseModel.extract_features:
            return f"a {name} that is not {base.__name__}, or overrides extract_features"
        forward = cls.forward is Actor.forward if base is Actor else cls.q1_forward is Critic.q1_forward
        if not forward:
            return f"a {name} that overrides its forward pass"
        reason = _features_reason(part)
        if reason is not None:
            return reason
        if any(True for _ in part.features_extractor.parameters()):
            return "a features extractor with parameters"
        if any(p.dtype != th.float32 for p in part.parameters()):
            return "parameters that are not float32"
    for actor in (policy.actor, policy.actor_target):
        layers = _mlp_layers(list(actor.mu))
        if not layers or layers[-1][1] != "tanh" or any(act is None for _, act in layers[:-1]):
            return "an actor that is not Linear/activation layers ending in tanh"
    for critic in (policy.critic, policy.critic_target):
        obs_layers = _mlp_layers(list(critic.obs_net))
        q_layers = _mlp_layers(list(critic.q_net))
        if obs_layers is None or not q_layers or q_layers[-1][1] is not None:
            return "a critic that is not Linear/activation layers"
        if any(act is None for _, act in obs_layers + q_layers[:-1]):
            return "a critic with consecutive Linear layers"
    for optimizer, part in ((policy.actor.optimizer, policy.actor), (policy.critic.optimizer, policy.critic)):
        reason = _optimizer_reason(optimizer)
        if reason is not None:
            return reason
        if {id(p) for p in optimizer.param_groups[0]["params"]} != {id(p) for p in part.parameters()}:
            return "an optimizer that does not train exactly its network's parameters"
        steps = {
            float(optimizer.state[p]["step"]) if "step" in optimizer.state.get(p, {}) else 0.0
            for p in part.parameters()
        }
        if len(steps) > 1:
            return "parameters with different Adam step counts"
    if policy.device.type != "cpu":
        return f"device {policy.device} (the fast path is verified on CPU only)"
    return None


def get_fast_update(model: DDPG, cached: FastMLPUpdate | None) -> tuple[FastMLPUpdate | None, str | None]:
    """
    The fast update to train ``model`` with: ``cached`` if it still matches the model, else a new one.

    :param model: the DDPG model
    :param cached: the update built by an earlier call, or None
    :return: the update and None, or None and the reason why the model needs the reference path
    """
    if cached is not None and cached.in_sync():
        return cached, None
    reason = unsupported_reason(model)
    if reason is None:
        return FastMLPUpdate(model), None
    if model.verbose >= 1 and reason != model.fast_path_fallback:
        print(f"DDPG trains with the reference update (train_impl='fast' does not apply: {reason})")
    return None, reason


# --------------------------------------------------------------------------------------------------------------------
# Flat parameters, gradients and Adam state
# --------------------------------------------------------------------------------------------------------------------


class _Dense:
    """
    One ``nn.Linear`` (and its activation) seen through views of the flat buffers.

    The first ``hidden_in`` input columns come from the layer below, the others (in the critic's layer where the
    action joins) are the action's.
    """

    __slots__ = (
        "action_weight",
        "activation",
        "bias",
        "grad_bias",
        "grad_weight",
        "hidden_in",
        "narrow_in",
        "weight",
        "weight_t",
    )

    def __init__(self, linear: nn.Linear, activation: str | None, action_dim: int = 0) -> None:
        self.weight = linear.weight.detach()  # shares the flat buffer, like the parameter itself
        self.weight_t = self.weight.t()
        self.bias = linear.bias.detach()
        self.grad_weight = linear.weight.grad  # views of the flat gradient (None for a target network)
        self.grad_bias = linear.bias.grad
        self.activation = activation
        self.hidden_in = self.weight.shape[1] - action_dim
        self.action_weight = self.weight[:, self.hidden_in :]  # the columns that multiply the action
        # A layer with a handful of inputs (an observation, the action): its weight gradient has a narrow dimension
        self.narrow_in = self.weight.shape[1] <= _NARROW


# Each view starts on a 64-byte boundary, as PyTorch's CPU allocator aligns every tensor (vector loads like it)
_ALIGN = 16


def _views(flat: th.Tensor, like: list[th.Tensor]) -> list[th.Tensor]:
    """Views of ``flat`` shaped as the tensors ``like``, each at an aligned offset (see :func:`_flat_size`)."""
    views, offset = [], 0
    for t in like:
        views.append(flat[offset : offset + t.numel()].view_as(t))
        offset += -(-t.numel() // _ALIGN) * _ALIGN
    return views


def _flat_size(like: list[th.Tensor]) -> int:
    return sum(-(-t.numel() // _ALIGN) * _ALIGN for t in like)


class _FlatNet:
    """
    A network whose parameters (and, if it has an optimizer, gradients and Adam state) live in flat buffers.

    The padding between views stays zero: zero gradient, zero moments, zero parameter through every update.

    :param module: the actor, critic or a target network
    :param optimizer: its optimizer (None for a target network)
    """

    def __init__(self, module: nn.Module, optimizer: th.optim.Optimizer | None) -> None:
        self.module = module
        self.optimizer = optimizer
        # In the optimizer's order (the same set as the module's, see unsupported_reason)
        self.params = list(module.parameters()) if optimizer is None else list(optimizer.param_groups[0]["params"])
        self.flat = th.zeros(_flat_size(self.params))
        for p, view in zip(self.params, _views(self.flat, self.params)):
            view.copy_(p.detach())
            p.data = view
        self.ptrs = [p.data_ptr() for p in self.params]
        if optimizer is None:
            return
        self.grad = th.zeros_like(self.flat)
        self.grads = _views(self.grad, self.params)
        for p, view in zip(self.params, self.grads):
            p.grad = view
        # Adam's moments and step counts as views of flat buffers, starting from any state the optimizer holds
        self.exp_avg, self.exp_avg_sq = th.zeros_like(self.flat), th.zeros_like(self.flat)
        self.steps = th.zeros(len(self.params))
        self.step = self.steps[0]  # a view: every parameter has the same step count (see unsupported_reason)
        exp_avgs, exp_avg_sqs = _views(self.exp_avg, self.params), _views(self.exp_avg_sq, self.params)
        for i, p in enumerate(self.params):
            old = optimizer.state.get(p, {})
            if "exp_avg" in old:
                exp_avgs[i].copy_(old["exp_avg"])
                exp_avg_sqs[i].copy_(old["exp_avg_sq"])
                self.steps[i] = float(old["step"])
            optimizer.state[p] = {"step": self.steps[i], "exp_avg": exp_avgs[i], "exp_avg_sq": exp_avg_sqs[i]}
        self.state = optimizer.state
        # The state's entries in its own order, for in_sync (which then needs no lookups keyed by tensors)
        self.entries = list(optimizer.state.values())
        self.entry_exp_avgs = list(map(_EXP_AVG, self.entries))

    def params_in_place(self) -> bool:
        """Whether every parameter is still its view of the flat buffer (``.to()`` or ``p.data = ...`` replace it)."""
        return list(map(th.Tensor.data_ptr, self.params)) == self.ptrs

    def in_sync(self) -> bool:
        """Whether parameters and optimizer still use the flat buffers (``load``, ``.to()``, ``zero_grad`` break it)."""
        # Called before every train(): map() and operator.is_ keep these per-parameter checks cheap
        if not self.params_in_place():
            return False
        if self.optimizer is None:
            return True
        trained, state = self.optimizer.param_groups[0]["params"], self.optimizer.state
        return (
            len(trained) == len(self.params)
            and all(map(operator.is_, trained, self.params))
            and all(map(operator.is_, map(_GRAD, self.params), self.grads))
            # load_state_dict() replaces the whole state; an entry or its moments may be replaced one by one
            and state is self.state
            and len(state) == len(self.entries)
            and all(map(operator.is_, state.values(), self.entries))
            and all(map(operator.is_, map(_EXP_AVG, self.entries), self.entry_exp_avgs))
        )

    def clip_grad_norm(self, max_norm: float) -> None:
        """``th.nn.utils.clip_grad_norm_(params, max_norm)``: one norm over the flat gradient (its padding is zero)."""
        total_norm = th.linalg.vector_norm(self.grad)
        self.grad.mul_(th.clamp(max_norm / (total_norm + 1e-6), max=1.0))

    def adam_step(self) -> None:
        """
        One step of the network's Adam/AdamW with its current hyperparameters, run once on the flat buffers.

        PyTorch's fused CPU kernel (``torch._fused_adam_``/``_fused_adamw_``, what ``Adam(fused=True)`` runs) does it
        in one pass over the buffers, whichever variant the user's optimizer was built with: the single-tensor and
        foreach formulas compute the same update in separate passes (sqrt, division, ...), which cost several times
        more than the arithmetic on large nets. Where the kernel is missing (torch < 2.4 has it only on CUDA), the
        single-tensor formula runs on the flat buffers instead.
        """
        assert self.optimizer is not None  # only the actor and critic, which have one, take Adam steps
        group = self.optimizer.param_groups[0]
        lr, (beta1, beta2), eps, weight_decay = group["lr"], group["betas"], group["eps"], group["weight_decay"]
        decoupled = group.get("decoupled_weight_decay", False) or isinstance(self.optimizer, th.optim.AdamW)
        self.steps.add_(1)
        if _fused_adam_on_cpu():
            fused = th._fused_adamw_ if decoupled else th._fused_adam_
            fused(
                [self.flat],
                [self.grad],
                [self.exp_avg],
                [self.exp_avg_sq],
                [],
                [self.step],
                amsgrad=False,
                lr=lr,
                beta1=beta1,
                beta2=beta2,
                weight_decay=weight_decay,
                eps=eps,
                maximize=False,
                grad_scale=None,
                found_inf=None,
            )
            return
        # torch.optim.adam._single_tensor_adam's formula
        grad = self.grad
        if weight_decay != 0:
            if decoupled:
                self.flat.mul_(1 - lr * weight_decay)
            else:
                grad = grad.add(self.flat, alpha=weight_decay)
        self.exp_avg.lerp_(grad, 1 - beta1)
        self.exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
        step = self.step.item()
        step_size = lr / (1 - beta1**step)
        denom = (self.exp_avg_sq.sqrt() / (1 - beta2**step) ** 0.5).add_(eps)
        self.flat.addcdiv_(self.exp_avg, denom, value=-step_size)

    def soft_update_from(self, source: _FlatNet, tau: float) -> None:
        """SB3's ``polyak_update(source, self, tau)``, ``target = (1 - tau) * target + tau * source``, in one pass."""
        self.flat.lerp_(source.flat, tau)


@functools.cache
def _fused_adam_on_cpu() -> bool:
    """Whether this torch build has the fused Adam kernel for CPU tensors (torch >= 2.4)."""
    param, grad, state = th.zeros(1), th.ones(1), [th.zeros(1), th.zeros(1), th.ones(())]
    try:
        th._fused_adam_(
            [param], [grad], [state[0]], [state[1]], [], [state[2]], amsgrad=False, lr=1e-3, beta1=0.9,
            beta2=0.999, weight_decay=0.0, eps=1e-8, maximize=False, grad_scale=None, found_inf=None,
        )  # fmt: skip
    except (RuntimeError, NotImplementedError, AttributeError):
        return False
    return bool(param.item() < 0)  # one step against a positive gradient


# --------------------------------------------------------------------------------------------------------------------
# Sampling
# --------------------------------------------------------------------------------------------------------------------


class _DirectSampler:
    """
    Batches gathered straight from a plain ``ReplayBuffer``'s NumPy arrays into preallocated arrays viewed by tensors.

    It draws exactly what ``ReplayBuffer.sample`` draws (the same ``np.random`` calls in the same order) and returns
    the same values, without the five ``th.tensor`` copies. CPU only, no ``VecNormalize``.

    :param buffer: the replay buffer
    :param batch_size: minibatch size
    :param gamma: discount factor
    """

    def __init__(self, buffer: ReplayBuffer, batch_size: int, gamma: float) -> None:
        self.buffer = buffer
        self.batch_size = batch_size
        self.gamma = gamma
        rows = buffer.buffer_size * buffer.n_envs
        # (buffer_size, n_envs, ...) -> (buffer_size * n_envs, ...): views, since SB3 allocates them contiguous
        self.arrays = (
            buffer.observations,
            getattr(buffer, "next_observations", None),
            buffer.actions,
            buffer.rewards,
            buffer.dones,
        )
        self.obs = buffer.observations.reshape(rows, -1)
        self.next_obs = None if buffer.optimize_memory_usage else buffer.next_observations.reshape(rows, -1)
        self.actions = buffer.actions.reshape(rows, -1)
        self.rewards = buffer.rewards.reshape(rows)
        self.dones = buffer.dones.reshape(rows)
        self.timeouts = buffer.timeouts.reshape(rows)
        # Torch-allocated (aligned like the reference's batches, see _ALIGN), filled through NumPy views
        obs_dtype = th.from_numpy(self.obs[:0]).dtype
        self.batch = Batch(
            th.empty((batch_size, self.obs.shape[1]), dtype=obs_dtype),
            th.empty((batch_size, self.actions.shape[1]), dtype=th.from_numpy(self.actions[:0]).dtype),
            th.empty((batch_size, self.obs.shape[1]), dtype=obs_dtype),
            th.empty((batch_size, 1)),
            th.empty((batch_size, 1)),
        )
        self.out_obs, self.out_actions, self.out_next_obs, out_rewards, out_bootstrap = (t.numpy() for t in self.batch)
        self.out_rewards, self.out_bootstrap = out_rewards[:, 0], out_bootstrap[:, 0]
        self.tmp_dones = np.empty(batch_size, dtype=self.dones.dtype)
        self.tmp_timeouts = np.empty(batch_size, dtype=self.timeouts.dtype)
        self.tmp_bootstrap = np.empty(batch_size, dtype=bool)
        # SB3 casts float64 observations in preprocessing (obs.float()); keep that exact too
        self.needs_cast = obs_dtype != th.float32

    @staticmethod
    def usable(buffer: ReplayBuffer, env: object, device: th.device) -> bool:
        """Whether ``buffer`` is a plain ``ReplayBuffer`` whose sampling this class reproduces."""
        cls = type(buffer)
        return (
            device.type == "cpu"
            and env is None
            and isinstance(buffer, ReplayBuffer)
            and cls.sample is ReplayBuffer.sample
            and cls._get_samples is ReplayBuffer._get_samples
            and all(
                a is None or a.flags.c_contiguous
                for a in (
                    buffer.observations,
                    getattr(buffer, "next_observations", None),
                    buffer.actions,
                    buffer.rewards,
                )
            )
            and buffer.dones.flags.c_contiguous
            and buffer.timeouts.flags.c_contiguous
        )

    def still_valid(self, buffer: ReplayBuffer, batch_size: int, gamma: float) -> bool:
        """Whether this sampler still reads ``buffer``'s current arrays with these settings."""
        b = buffer
        if b is not self.buffer or batch_size != self.batch_size or gamma != self.gamma:
            return False
        arrays = (b.observations, getattr(b, "next_observations", None), b.actions, b.rewards, b.dones)
        return all(x is y for x, y in zip(arrays, self.arrays))

    def sample(self) -> Batch:
        buffer, n = self.buffer, self.batch_size
        # The index draws of ReplayBuffer.sample and ReplayBuffer._get_samples, in the same order
        if not buffer.optimize_memory_usage:
            batch_inds = np.random.randint(0, buffer.buffer_size if buffer.full else buffer.pos, size=n)
        elif buffer.full:
            batch_inds = (np.random.randint(1, buffer.buffer_size, size=n) + buffer.pos) % buffer.buffer_size
        else:
            batch_inds = np.random.randint(0, buffer.pos, size=n)
        env_inds: int | np.ndarray
        if buffer.n_envs == 1:  # randint(0, 1) returns zeros without drawing from the generator: skip it
            env_inds, rows = 0, batch_inds
        else:
            env_inds = np.random.randint(0, high=buffer.n_envs, size=(n,))
            rows = batch_inds * buffer.n_envs + env_inds
        np.take(self.obs, rows, axis=0, out=self.out_obs)
        if self.next_obs is None:
            next_rows = ((batch_inds + 1) % buffer.buffer_size) * buffer.n_envs + env_inds
            np.take(self.obs, next_rows, axis=0, out=self.out_next_obs)
        else:
            np.take(self.next_obs, rows, axis=0, out=self.out_next_obs)
        np.take(self.actions, rows, axis=0, out=self.out_actions)
        np.take(self.rewards, rows, out=self.out_rewards)
        # done = done and not a time-limit truncation (SB3's formula); the target bootstraps with (1 - done) * gamma
        # With 0/1 flags, "not (done and not timeout)" is "done <= timeout"
        np.take(self.dones, rows, out=self.tmp_dones)
        np.take(self.timeouts, rows, out=self.tmp_timeouts)
        np.less_equal(self.tmp_dones, self.tmp_timeouts, out=self.tmp_bootstrap)
        np.multiply(self.tmp_bootstrap, np.float32(self.gamma), out=self.out_bootstrap)
        if self.needs_cast:
            return self.batch._replace(
                features=self.batch.features.float(), next_features=self.batch.next_features.float()
            )
        return self.batch


def _flat_features(obs: th.Tensor | dict[str, th.Tensor], keys: list[str] | None) -> th.Tensor:
    """What FlattenExtractor / a flat CombinedExtractor compute from a sampled batch of observations."""
    if keys is None:  # then obs is a tensor, else a dict of them
        flat_obs = cast(th.Tensor, obs)
        return flat_obs.reshape(flat_obs.shape[0], -1).float()
    dict_obs = cast("dict[str, th.Tensor]", obs)
    return th.cat([dict_obs[key].reshape(dict_obs[key].shape[0], -1).float() for key in keys], dim=1)


# --------------------------------------------------------------------------------------------------------------------
# The update
# --------------------------------------------------------------------------------------------------------------------


def _forward(
    layers: list[_Dense],
    x: th.Tensor,
    action: th.Tensor | None = None,
    join: int = -1,
    inputs: list[th.Tensor] | None = None,
    outputs: list[th.Tensor] | None = None,
) -> th.Tensor:
    """
    Forward pass of an MLP, as its modules compute it; ``action`` joins the input of layer ``join`` (the critic).

    :param inputs: if given, receives each layer's input (for the weight gradients)
    :param outputs: if given, receives each layer's output after its activation (for the backward pass)
    :return: the network's output
    """
    h = x
    for i, layer in enumerate(layers):
        if i == join:
            assert action is not None  # a join layer is only ever given with the action
            h = th.cat([h, action], dim=1)
        if inputs is not None:
            inputs.append(h)
        h = th.addmm(layer.bias, h, layer.weight_t)  # F.linear on a batch
        if layer.activation == "relu":
            h = h.relu_()
        elif layer.activation == "tanh":
            h = h.tanh_()
        if outputs is not None:
            outputs.append(h)
    return h


def _backward(
    layers: list[_Dense],
    outputs: list[th.Tensor],
    grad: th.Tensor,
    inputs: list[th.Tensor] | None = None,
    join: int = -1,
    to_action: bool = False,
) -> th.Tensor | None:
    """
    Backward pass of an MLP from ``grad``, the gradient of the loss with respect to its output.

    Each step is what autograd runs for ``F.linear`` (``AddmmBackward0``: weight gradient ``grad.T @ input``, bias
    gradient ``grad.sum(0)``, input gradient ``grad @ weight``), ``ReLU`` and ``Tanh`` (``threshold_backward``,
    ``tanh_backward`` of the output) and ``th.cat`` (slices of the joint input's gradient).

    :param outputs: each layer's output after its activation, from :func:`_forward`
    :param inputs: if given, each layer's input: every layer's weight and bias gradients are then written into its
        ``grad_weight`` and ``grad_bias`` (the critic's and the actor's own steps)
    :param join: the layer whose input includes the action (critic), -1 for none
    :param to_action: stop at layer ``join`` and return the gradient with respect to the action (the actor's loss
        going through the critic), computing no weight gradient
    :return: the gradient with respect to the action, if asked for
    """
    stop = join if to_action else 0
    for i in range(len(layers) - 1, stop - 1, -1):
        layer = layers[i]
        # In place: grad is this function's own intermediate (or the caller's, which it does not reuse)
        if layer.activation == "relu":
            grad = _threshold_backward(grad, outputs[i], 0, grad_input=grad)
        elif layer.activation == "tanh":
            grad = _tanh_backward(grad, outputs[i], grad_input=grad)
        if inputs is not None:
            assert layer.grad_weight is not None  # given inputs, these are the actor's or critic's own layers
            if layer.narrow_in:
                # (input.T @ grad).T: MKL's kernels for a product with a narrow *result* (out x 3) are several
                # times slower than for the transposed one (3 x out)
                layer.grad_weight.copy_(th.mm(inputs[i].t(), grad).t())
            else:
                th.mm(grad.t(), inputs[i], out=layer.grad_weight)
            th.sum(grad, dim=0, out=layer.grad_bias)
        if i == join and to_action:  # the gradient of th.cat([hidden, action]) with respect to the action only
            return grad.mm(layer.action_weight)
        if i > stop:  # the first layer's input (observation features) needs no gradient
            # a layer with one output (Q): an outer product, cheaper as a broadcast than as a GEMM with k = 1
            grad = grad * layer.weight if layer.weight.shape[0] == 1 else grad.mm(layer.weight)
            if i == join:  # the gradient of th.cat([hidden, action]) splits into its parts
                grad = grad[:, : layer.hidden_in]
    return None


def _actor_layers(actor: Actor) -> list[_Dense]:
    layers = _mlp_layers(list(actor.mu))
    assert layers is not None  # unsupported_reason checked the actor is an MLP
    return [_Dense(linear, act) for linear, act in layers]


def _critic_layers(critic: Critic) -> tuple[list[_Dense], int]:
    """The critic's layers and the index of the one whose input includes the action."""
    before = _mlp_layers(list(critic.obs_net)) or []
    after = _mlp_layers(list(critic.q_net)) or []
    action_dim = get_action_dim(critic.action_space)  # flattened: Box actions may have several dimensions
    layers = [_Dense(linear, act) for linear, act in before]
    layers += [_Dense(linear, act, action_dim if i == 0 else 0) for i, (linear, act) in enumerate(after)]
    return layers, len(before)


class FastMLPUpdate:
    """
    DDPG's gradient steps for MLP actor and critic, without autograd or ``optimizer.step()``.

    Built by ``DDPG.train`` on first use (and again whenever the model's modules, optimisers or replay buffer were
    replaced, e.g. by ``load``): it moves the networks' parameters, gradients and Adam state into flat buffers.

    :param model: the DDPG model, for which :func:`unsupported_reason` returned None
    """

    def __init__(self, model: DDPG) -> None:
        self.model = model
        self.policy = policy = model.policy
        self.actor = _FlatNet(policy.actor, policy.actor.optimizer)
        self.critic = _FlatNet(policy.critic, policy.critic.optimizer)
        self.actor_target = _FlatNet(policy.actor_target, None)
        self.critic_target = _FlatNet(policy.critic_target, None)
        self.nets = (self.actor, self.critic, self.actor_target, self.critic_target)
        self.actor_layers = _actor_layers(policy.actor)
        self.actor_target_layers = _actor_layers(policy.actor_target)
        self.critic_layers, self.join = _critic_layers(policy.critic)
        self.critic_target_layers, _ = _critic_layers(policy.critic_target)
        space = policy.actor.observation_space
        self.dict_keys = (
            list(cast(CombinedExtractor, policy.actor.features_extractor).extractors)
            if isinstance(space, spaces.Dict)
            else None
        )
        self.sampler: _DirectSampler | None = None
        # sample_action reproduces BasePolicy.predict -> DDPGPolicy._predict -> Actor.forward: only if none is changed
        actor = policy.actor
        self.predict_ok = (
            policy.device.type == "cpu"
            and isinstance(policy.observation_space, spaces.Box)
            and type(policy).predict is BasePolicy.predict
            and type(policy)._predict is DDPGPolicy._predict
            and type(policy).obs_to_tensor is BasePolicy.obs_to_tensor
            and type(policy).unscale_action is BasePolicy.unscale_action
            and type(actor).forward is Actor.forward
            and type(actor).extract_features is BaseModel.extract_features
            and not any(
                "predict" in vars(obj) or "_predict" in vars(obj) or "forward" in vars(obj) for obj in (policy, actor)
            )
            and not any(m._forward_hooks or m._forward_pre_hooks for m in (policy, *actor.modules()))
            and policy.squash_output
            and all(layer.activation in ("relu", "tanh") for layer in self.actor_layers)
        )
        # BasePolicy.unscale_action is low + 0.5 * (a + 1) * (high - low): its constant factor once (see _unscale)
        self._action_space = cast(spaces.Box, policy.action_space)
        self._action_half_range = 0.5 * (self._action_space.high - self._action_space.low)
        self._neg_mean_grads: dict[int, th.Tensor] = {}
        # Multiply-adds per sample of one update, as benchmarks/throughput.py counts them: the target networks'
        # forward, the critic's forward and backward, the actor's forward and backward through the critic
        actor_macs = sum(layer.weight.numel() for layer in self.actor_layers)
        critic_macs = sum(layer.weight.numel() for layer in self.critic_layers)
        self.macs_per_sample = 3 * actor_macs + 6 * critic_macs

    def in_sync(self) -> bool:
        """Whether the flat buffers still back the model's networks and optimisers (else rebuild this object)."""
        policy = self.model.policy
        if policy is not self.policy:
            return False
        # Submodules straight from _modules: nn.Module.__getattr__ costs more than the rest of this check
        modules = policy._modules
        if any(net.module is not modules.get(name) for net, name in zip(self.nets, _NETS)):
            return False
        for net in (self.actor, self.critic):
            if (
                net.optimizer is None
                or net.module.optimizer is not net.optimizer
                or _optimizer_reason(net.optimizer) is not None
            ):
                return False
        return all(net.in_sync() for net in self.nets)

    def sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None, n_envs: int
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """
        What SB3's ``OffPolicyAlgorithm._sample_action`` returns once learning has started, without ``predict``.

        The actor's forward pass runs directly on its parameters, with the very ops ``nn.Linear``, ``nn.ReLU`` and
        ``nn.Tanh`` run, and the rest is SB3's: the noise, the clipping, ``unscale_action`` for the env. SB3's
        ``unscale_action``/``scale_action`` round trip between ``predict`` and the noise is left out (it changes
        the action by a rounding error at most).

        :param learning_starts: steps of uniform random actions before the policy acts
        :param action_noise: the action noise, or None
        :param n_envs: number of envs
        :return: the action for the env and the scaled action for the replay buffer, or None where this does not
            apply (warm-up, Dict observations, a policy or actor that overrides prediction, a GPU, parameters no
            longer in the flat buffers): then SB3's ``_sample_action`` is the one to call
        """
        model, policy = self.model, self.policy
        if not self.predict_ok or model.num_timesteps < learning_starts or model.policy is not policy:
            return None
        if policy._modules.get("actor") is not self.actor.module or not self.actor.params_in_place():
            return None  # (_modules: see in_sync)
        # BasePolicy.predict: eval mode (which collect_rollouts has set already, as a rule), obs_to_tensor, the
        # actor, numpy, unscale
        if policy.training:
            policy.set_training_mode(False)
        # predict_ok checked the observation space is a Box; DDPG's action space is one too
        observation = np.asarray(model._last_obs, dtype=np.float32).reshape(n_envs, -1)  # obs_to_tensor, flattened
        # No th.no_grad() needed (it costs more than a layer here): the weights are detached views, the input is new
        h = th.from_numpy(observation)
        for layer in self.actor_layers:
            h = th.addmm(layer.bias, h, layer.weight_t)  # what F.linear does on a batch
            h = h.relu_() if layer.activation == "relu" else h.tanh_()
        # OffPolicyAlgorithm._sample_action for a Box action space. The actor's tanh output is already the scaled
        # action: predict()'s unscale_action and _sample_action's scale_action undo each other (to rounding)
        scaled_action = h.numpy().reshape((-1, *self._action_space.shape))
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        return self._unscale(scaled_action), scaled_action

    def _unscale(self, scaled_action: np.ndarray) -> np.ndarray:
        """
        ``BasePolicy.unscale_action``, bit for bit, with its constant terms computed once.

        ``0.5 * (a + 1) * (high - low)`` equals ``(a + 1) * (0.5 * (high - low))`` exactly: a product by 0.5 only
        changes the exponent, so both are the rounding of the same number.
        """
        space = self.policy.action_space
        if space is not self._action_space:  # replaced: use SB3's formula on the new bounds
            return self.policy.unscale_action(scaled_action)
        return space.low + (scaled_action + 1.0) * self._action_half_range

    def _sample(self, batch_size: int) -> Batch:
        model = self.model
        buffer, env = model.replay_buffer, model._vec_normalize_env
        assert buffer is not None  # set up with the model, as the reference path asserts too
        if env is None and self.sampler is not None and self.sampler.still_valid(buffer, batch_size, model.gamma):
            return self.sampler.sample()
        if _DirectSampler.usable(buffer, env, model.device):
            self.sampler = _DirectSampler(buffer, batch_size, model.gamma)
            return self.sampler.sample()
        # HER, n-step, Dict, VecNormalize, GPU...: the buffer's own sample(), then flatten the observations
        data = buffer.sample(batch_size, env=env)
        data_discounts: th.Tensor | None = getattr(data, "discounts", None)  # n-step buffers; older SB3 has none
        discounts = data_discounts if data_discounts is not None else model.gamma
        return Batch(
            _flat_features(data.observations, self.dict_keys),
            data.actions,
            _flat_features(data.next_observations, self.dict_keys),
            data.rewards,
            (1 - data.dones) * discounts,
        )

    def _grad_of_neg_mean(self, q: th.Tensor) -> th.Tensor:
        """d(-q.mean())/dq as autograd forms it (``-1 / numel`` in float32), kept per batch size."""
        grad = self._neg_mean_grads.get(q.shape[0])
        if grad is None:
            grad = th.full_like(q, -1.0) / q.numel()
            self._neg_mean_grads[q.shape[0]] = grad
        return grad

    def train(self, gradient_steps: int, batch_size: int) -> tuple[float, float, float]:
        """
        Run ``gradient_steps`` updates on minibatches of ``batch_size``.

        Small networks are trained on one torch thread whatever ``torch.get_num_threads()`` says (and the setting
        is restored afterwards): below :data:`SINGLE_THREAD_MFLOP` per update every op is too small to gain from a
        second thread, and the threads' synchronisation makes it slower (measured in ``docs/performance.rst``). The
        choice depends only on the sizes, so a seeded run stays reproducible.

        :return: the mean critic loss, actor loss and Q-value over the steps, as the reference path logs them
        """
        threads = th.get_num_threads()
        single = threads > 1 and 2e-6 * self.macs_per_sample * batch_size < SINGLE_THREAD_MFLOP
        if not single:
            return self._train_steps(gradient_steps, batch_size)
        th.set_num_threads(1)
        try:
            return self._train_steps(gradient_steps, batch_size)
        finally:
            th.set_num_threads(threads)

    def _train_steps(self, gradient_steps: int, batch_size: int) -> tuple[float, float, float]:
        model = self.model
        tau, max_grad_norm, huber = model.tau, model.max_grad_norm, model.critic_loss == "huber"
        actor, critic, join = self.actor_layers, self.critic_layers, self.join
        logs: list[th.Tensor] = []  # per step: the critic loss, mean Q(s, mu(s)) and mean Q(s, a)
        with th.no_grad():
            for _ in range(gradient_steps):
                x, actions, next_x, rewards, bootstrap = self._sample(batch_size)

                # Bellman target r + (1 - done) * gamma * Q'(s', mu'(s')), from the target networks
                next_actions = _forward(self.actor_target_layers, next_x)
                next_q = _forward(self.critic_target_layers, next_x, next_actions, join)
                target_q = th.addcmul(rewards, bootstrap, next_q)

                # Critic step: the loss's gradient (what MseLossBackward0 / SmoothL1LossBackward0 give), backward, Adam
                inputs: list[th.Tensor] = []
                outputs: list[th.Tensor] = []
                current_q = _forward(critic, x, actions, join, inputs, outputs)
                td_error = current_q - target_q
                if huber:
                    grad_q = td_error.clamp(-1.0, 1.0).mul_(1.0 / current_q.numel())
                else:
                    grad_q = td_error * (2.0 / current_q.numel())
                _backward(critic, outputs, grad_q, inputs, join)
                if max_grad_norm is not None:
                    self.critic.clip_grad_norm(max_grad_norm)
                self.critic.adam_step()

                # Actor step: ascend Q(s, mu(s)); the gradient goes through the (updated) critic to the action only
                actor_inputs: list[th.Tensor] = []
                actor_outputs: list[th.Tensor] = []
                critic_outputs: list[th.Tensor] = []
                pi = _forward(actor, x, inputs=actor_inputs, outputs=actor_outputs)
                q_pi = _forward(critic, x, pi, join, outputs=critic_outputs)
                grad_pi = _backward(critic, critic_outputs, self._grad_of_neg_mean(q_pi), join=join, to_action=True)
                assert grad_pi is not None  # to_action=True returns the gradient with respect to the action
                _backward(actor, actor_outputs, grad_pi, actor_inputs)
                if max_grad_norm is not None:
                    self.actor.clip_grad_norm(max_grad_norm)
                self.actor.adam_step()

                # Soft update of the targets (no batch norm here, so no running statistics to copy)
                self.critic_target.soft_update_from(self.critic, tau)
                self.actor_target.soft_update_from(self.actor, tau)

                # The three logged means in one reduction: the loss is the mean of the per-sample losses. A sum
                # (divided below) costs half as much as a mean over this narrow tensor
                per_sample_loss = (
                    F.smooth_l1_loss(td_error, th.zeros_like(td_error), reduction="none")
                    if huber
                    else td_error.square()
                )
                logs.append(th.cat([per_sample_loss, q_pi, current_q], dim=1).sum(0))

            # One host sync for the logs of all the steps
            values = th.stack(logs).tolist()
            critic_losses, q_pi_sums, q_sums = zip(*values)
        # the mean over steps of each step's mean, as the reference path logs them
        count = len(values) * current_q.shape[0]
        return sum(critic_losses) / count, -sum(q_pi_sums) / count, sum(q_sums) / count
