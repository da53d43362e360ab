"""
:class:`FastMLPUpdate`: DDPG's gradient steps on the flat buffers, and its forward pass for acting.

It depends on the policy (its networks and optimizers), the replay buffer and the explicit values of
:class:`UpdateSettings`, never on the whole model: ``DDPG.train`` and ``DDPG._sample_action`` pass them in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.torch_layers import CombinedExtractor
from stable_baselines3.common.vec_env import VecNormalize
from torch.nn import functional as F

from sb3_ddpg_ext.fast.flat import FlatNet
from sb3_ddpg_ext.fast.layers import actor_layers, critic_layers, mlp_backward, mlp_forward
from sb3_ddpg_ext.fast.sampler import DirectSampler, sample_batch
from sb3_ddpg_ext.fast.support import optimizer_reason, unsupported_reason
from sb3_ddpg_ext.policies import Actor, DDPGPolicy

# Below this many matmul MFLOP per update, train on one thread (see FastMLPUpdate.train)
SINGLE_THREAD_MFLOP = 40.0
# The policy's networks, in the order of FastMLPUpdate.nets
_NETS = ("actor", "critic", "actor_target", "critic_target")


@dataclass(frozen=True, slots=True)
class UpdateSettings:
    """
    The algorithm's values the update reads, given at each ``train()`` call (the model's attributes may change).

    :param gamma: discount factor
    :param tau: soft update coefficient of the target networks
    :param max_grad_norm: clip each network's gradient norm to this (None: no clipping)
    :param huber: regress the critic with the smooth L1 loss instead of the squared error
    :param policy_delay: update the actor and the targets every this many gradient steps (TD3: 2)
    :param target_policy_noise: std of the target policy smoothing noise (0: none, nothing drawn)
    :param target_noise_clip: the smoothing noise is clipped to plus or minus this
    """

    gamma: float
    tau: float
    max_grad_norm: float | None = None
    huber: bool = False
    policy_delay: int = 1
    target_policy_noise: float = 0.0
    target_noise_clip: float = 0.5


def get_fast_update(policy: DDPGPolicy, cached: FastMLPUpdate | None) -> tuple[FastMLPUpdate | None, str | None]:
    """
    The fast update to train ``policy`` with: ``cached`` if it still matches the policy, else a new one.

    :param policy: the model's policy
    :param cached: the update built by an earlier call, or None
    :return: the update and None, or None and the reason why the policy needs the reference update
    """
    if cached is not None and cached.in_sync(policy):
        return cached, None
    reason = unsupported_reason(policy)
    if reason is None:
        return FastMLPUpdate(policy), None
    return None, reason


class FastMLPUpdate:
    """
    DDPG's gradient steps for MLP actor and critic, without autograd or ``optimizer.step()``.

    Built by ``DDPG.train`` on first use (and again whenever the policy's modules or optimisers were replaced, e.g.
    by ``load``): it moves the networks' parameters, gradients and Adam state into flat buffers.

    :param policy: the model's policy, for which :func:`unsupported_reason` returned None
    """

    def __init__(self, policy: DDPGPolicy) -> None:
        self.policy = policy
        self.actor = FlatNet(policy.actor, policy.actor.optimizer)
        self.critic = FlatNet(policy.critic, policy.critic.optimizer)
        self.actor_target = FlatNet(policy.actor_target, None)
        self.critic_target = FlatNet(policy.critic_target, None)
        self.nets = (self.actor, self.critic, self.actor_target, self.critic_target)
        self.actor_layers = actor_layers(policy.actor)
        self.actor_target_layers = actor_layers(policy.actor_target)
        # One list of layers per Q-network (clipped double-Q: two); the actor follows the first
        n_critics = policy.critic.n_critics
        self.critics_layers = [critic_layers(policy.critic, i)[0] for i in range(n_critics)]
        self.critic_targets_layers = [critic_layers(policy.critic_target, i)[0] for i in range(n_critics)]
        self.critic_layers, self.join = self.critics_layers[0], critic_layers(policy.critic)[1]
        space = policy.actor.observation_space
        self.dict_keys = (
            list(cast(CombinedExtractor, policy.actor.features_extractor).extractors)
            if isinstance(space, spaces.Dict)
            else None
        )
        self.sampler: DirectSampler | None = None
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
        # BasePolicy.unscale_action is low + 0.5 * (a + 1) * (high - low): its constant factor once (see _unscale);
        # BasePolicy.scale_action is 2 * ((a - low) / (high - low)) - 1: its range once (see _scale)
        self._action_space = cast(spaces.Box, policy.action_space)
        self._action_range = self._action_space.high - self._action_space.low
        self._action_half_range = 0.5 * self._action_range
        self._sb3_scale = type(policy).scale_action is BasePolicy.scale_action and "scale_action" not in vars(policy)
        self._neg_mean_grads: dict[int, th.Tensor] = {}
        # Multiply-adds per sample of one update, as benchmarks/perf/throughput.py counts them: the target networks'
        # forward, the critics' forward and backward, the actor's forward and backward through the first critic
        actor_macs = sum(layer.weight.numel() for layer in self.actor_layers)
        critic_macs = sum(layer.weight.numel() for layer in self.critic_layers)
        self.macs_per_sample = 3 * actor_macs + (4 * n_critics + 2) * critic_macs

    def in_sync(self, policy: DDPGPolicy) -> bool:
        """Whether the flat buffers still back ``policy``'s networks and optimisers (else rebuild this object)."""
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
                or optimizer_reason(net.optimizer) is not None
            ):
                return False
        return all(net.in_sync() for net in self.nets)

    def sample_action(
        self,
        policy: DDPGPolicy,
        observation: np.ndarray | dict[str, np.ndarray] | None,
        action_noise: ActionNoise | None,
        n_envs: int,
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """
        What SB3's ``OffPolicyAlgorithm._sample_action`` returns once learning has started, without ``predict``.

        The actor's forward pass runs directly on its parameters, with the very ops ``nn.Linear``, ``nn.ReLU`` and
        ``nn.Tanh`` run, and the rest is SB3's: ``predict``'s ``unscale_action``, ``_sample_action``'s
        ``scale_action``, the noise, the clipping, ``unscale_action`` for the env. The result is SB3's bit for bit,
        which exact resume needs: the round trip ``scale_action(unscale_action(a))`` changes ``a`` by a rounding
        error, and a resumed process takes its first action with SB3's ``_sample_action`` (this object is built by
        the first ``train()`` call), the uninterrupted run with this one. The caller keeps the warm-up steps
        (uniform random actions) to SB3.

        :param policy: the model's policy now (if it is not the one this update was built for, None is returned)
        :param observation: the last observation of each env (the model's ``_last_obs``)
        :param action_noise: the action noise, or None
        :param n_envs: number of envs
        :return: the action for the env and the scaled action for the replay buffer, or None where this does not
            apply (Dict observations, a policy or actor that overrides prediction, a GPU, parameters no longer in
            the flat buffers): then SB3's ``_sample_action`` is the one to call
        """
        if not self.predict_ok or policy is not self.policy:
            return None
        if policy._modules.get("actor") is not self.actor.module or not self.actor.params_in_place():
            return None  # (_modules: see in_sync)
        # BasePolicy.predict: eval mode (which collect_rollouts has set already, as a rule), obs_to_tensor, the
        # actor, numpy, unscale
        if policy.training:
            policy.set_training_mode(False)
        # predict_ok checked the observation space is a Box (so observation is an array); DDPG's action space is
        # one too
        flat_obs = np.asarray(observation, dtype=np.float32).reshape(n_envs, -1)  # obs_to_tensor, flattened
        # No th.no_grad() needed (it costs more than a layer here): the weights are detached views, the input is new
        h = th.from_numpy(flat_obs)
        for layer in self.actor_layers:
            h = th.addmm(layer.bias, h, layer.weight_t)  # what F.linear does on a batch
            h = h.relu_() if layer.activation == "relu" else h.tanh_()
        # predict()'s unscale_action, then OffPolicyAlgorithm._sample_action for a Box action space: scale_action
        # (which undoes unscale_action only to rounding: kept, to give SB3's bits), noise, clipping, unscale_action
        action = h.numpy().reshape((-1, *self._action_space.shape))
        space = policy.action_space
        if space is self._action_space and self._sb3_scale:  # _scale(_unscale(action)), inlined (a few us a step)
            low = space.low
            scaled_action = 2.0 * ((low + (action + 1.0) * self._action_half_range - low) / self._action_range) - 1.0
        else:
            scaled_action = self._scale(self._unscale(action))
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

    def _scale(self, action: np.ndarray) -> np.ndarray:
        """``policy.scale_action``, bit for bit: SB3's formula with ``high - low`` computed once."""
        space = self.policy.action_space
        if space is not self._action_space or not self._sb3_scale:  # replaced bounds or an overridden method
            return self.policy.scale_action(action)
        return 2.0 * ((action - space.low) / self._action_range) - 1.0

    def _grad_of_neg_mean(self, q: th.Tensor) -> th.Tensor:
        """d(-q.mean())/dq as autograd forms it (``-1 / numel`` in float32), kept per batch size."""
        grad = self._neg_mean_grads.get(q.shape[0])
        if grad is None:
            grad = th.full_like(q, -1.0) / q.numel()
            self._neg_mean_grads[q.shape[0]] = grad
        return grad

    def train(
        self,
        replay_buffer: ReplayBuffer,
        gradient_steps: int,
        batch_size: int,
        settings: UpdateSettings,
        vec_normalize_env: VecNormalize | None = None,
        n_updates: int = 0,
    ) -> tuple[float, float | None, list[float]]:
        """
        Run ``gradient_steps`` updates on minibatches of ``batch_size`` from ``replay_buffer``.

        Small networks are trained on one torch thread whatever ``torch.get_num_threads()`` says (and the setting
        is restored afterwards): below :data:`SINGLE_THREAD_MFLOP` per update every op is too small to gain from a
        second thread, and the threads' synchronisation makes it slower (measured in ``docs/performance.rst``). The
        choice depends only on the sizes, so a seeded run stays reproducible.

        :param replay_buffer: the buffer to sample from
        :param gradient_steps: number of gradient steps
        :param batch_size: minibatch size
        :param settings: discount, soft update coefficient, gradient clipping and critic loss
        :param vec_normalize_env: the ``VecNormalize`` wrapper whose statistics normalise the batches, or None
        :param n_updates: gradient steps done before this call (the model's ``_n_updates``): step ``k`` of this call
            updates the actor and the targets when ``n_updates + k`` is a multiple of ``settings.policy_delay``
        :return: the mean critic loss, actor loss (None if no step updated the actor) and each critic's mean Q-value
            over the steps, as the reference path logs them
        """
        threads = th.get_num_threads()
        single = threads > 1 and 2e-6 * self.macs_per_sample * batch_size < SINGLE_THREAD_MFLOP
        args = (replay_buffer, gradient_steps, batch_size, settings, vec_normalize_env, n_updates)
        if not single:
            return self._train_steps(*args)
        th.set_num_threads(1)
        try:
            return self._train_steps(*args)
        finally:
            th.set_num_threads(threads)

    def _train_steps(
        self,
        replay_buffer: ReplayBuffer,
        gradient_steps: int,
        batch_size: int,
        settings: UpdateSettings,
        vec_normalize_env: VecNormalize | None,
        n_updates: int,
    ) -> tuple[float, float | None, list[float]]:
        gamma, tau, max_grad_norm, huber = settings.gamma, settings.tau, settings.max_grad_norm, settings.huber
        noise_std, noise_clip = settings.target_policy_noise, settings.target_noise_clip
        actor, join = self.actor_layers, self.join
        critic_logs: list[th.Tensor] = []  # per step: the critic loss and each critic's mean Q(s, a), as sums
        actor_logs: list[th.Tensor] = []  # per actor step: the sum of Q(s, mu(s))
        with th.no_grad():
            for step in range(1, gradient_steps + 1):
                batch, self.sampler = sample_batch(
                    replay_buffer, batch_size, gamma, vec_normalize_env, self.dict_keys, self.sampler
                )
                x, actions, next_x, rewards, bootstrap = batch

                # Bellman target r + (1 - done) * gamma * min_i Q'_i(s', a'), from the target networks, with
                # a' = mu'(s') or its smoothed version: the reference's noise, drawn by the same call in the same order
                next_actions = mlp_forward(self.actor_target_layers, next_x)
                if noise_std > 0:
                    noise = actions.clone().normal_(0, noise_std).clamp_(-noise_clip, noise_clip)
                    next_actions = (next_actions + noise).clamp_(-1, 1)
                next_q = mlp_forward(self.critic_targets_layers[0], next_x, next_actions, join)
                for target_layers in self.critic_targets_layers[1:]:
                    next_q = th.minimum(next_q, mlp_forward(target_layers, next_x, next_actions, join))
                target_q = th.addcmul(rewards, bootstrap, next_q)

                # Critic step: each critic's loss gradient (what MseLossBackward0 / SmoothL1LossBackward0 give, the
                # sum of the losses passing it unchanged), its backward, then one Adam step over all of them
                step_logs: list[th.Tensor] = []
                for critic in self.critics_layers:
                    inputs: list[th.Tensor] = []
                    outputs: list[th.Tensor] = []
                    current_q = mlp_forward(critic, x, actions, join, inputs, outputs)
                    td_error = current_q - target_q
                    if huber:
                        grad_q = td_error.clamp(-1.0, 1.0).mul_(1.0 / current_q.numel())
                    else:
                        grad_q = td_error * (2.0 / current_q.numel())
                    mlp_backward(critic, outputs, grad_q, inputs, join)
                    # The per-sample losses: their sum (divided below) is the mean, cheaper over this narrow tensor
                    step_logs.append(
                        F.smooth_l1_loss(td_error, th.zeros_like(td_error), reduction="none")
                        if huber
                        else td_error.square()
                    )
                    step_logs.append(current_q)
                if max_grad_norm is not None:
                    self.critic.clip_grad_norm(max_grad_norm)
                self.critic.adam_step()
                critic_logs.append(th.cat(step_logs, dim=1).sum(0))

                # Delayed policy updates: the actor and the targets only every policy_delay gradient steps
                if (n_updates + step) % settings.policy_delay != 0:
                    continue

                # Actor step: ascend Q_1(s, mu(s)); the gradient goes through the (updated) first critic to the
                # action only
                actor_inputs: list[th.Tensor] = []
                actor_outputs: list[th.Tensor] = []
                critic_outputs: list[th.Tensor] = []
                pi = mlp_forward(actor, x, inputs=actor_inputs, outputs=actor_outputs)
                q_pi = mlp_forward(self.critic_layers, x, pi, join, outputs=critic_outputs)
                grad_pi = mlp_backward(
                    self.critic_layers, critic_outputs, self._grad_of_neg_mean(q_pi), join=join, to_action=True
                )
                assert grad_pi is not None  # to_action=True returns the gradient with respect to the action
                mlp_backward(actor, actor_outputs, grad_pi, actor_inputs)
                if max_grad_norm is not None:
                    self.actor.clip_grad_norm(max_grad_norm)
                self.actor.adam_step()

                # Soft update of the targets (no batch norm here, so no running statistics to copy)
                self.critic_target.soft_update_from(self.critic, tau)
                self.actor_target.soft_update_from(self.actor, tau)
                actor_logs.append(q_pi.sum(0))

            # One host sync for the logs of all the steps
            sums = th.stack(critic_logs).tolist()
            actor_sums = th.stack(actor_logs).tolist() if actor_logs else []
        # the mean over steps of each step's mean, as the reference path logs them: the critic loss is the sum of
        # the critics' losses; the actor loss the mean over the steps that updated the actor
        rows = x.shape[0]
        columns = [sum(column) / (len(sums) * rows) for column in zip(*sums)]
        actor_loss = -sum(value for (value,) in actor_sums) / (len(actor_sums) * rows) if actor_sums else None
        return sum(columns[0::2]), actor_loss, columns[1::2]
