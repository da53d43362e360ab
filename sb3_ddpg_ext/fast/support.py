"""When the fast update applies: :func:`unsupported_reason` says why a policy needs the reference update."""

from __future__ import annotations

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import CombinedExtractor, FlattenExtractor
from torch import nn
from torch.optim import optimizer as _optim_module

from sb3_ddpg_ext.fast.layers import mlp_layers
from sb3_ddpg_ext.policies import Actor, Critic, DDPGPolicy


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


def optimizer_reason(optimizer: th.optim.Optimizer) -> str | None:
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


def unsupported_reason(policy: DDPGPolicy) -> str | None:
    """
    Why the fast update cannot train ``policy``, or None when it can.

    The fast path needs: actor and critic (each of its ``n_critics`` Q-networks) made of ``nn.Linear`` with
    ``ReLU``/``Tanh`` activations (no LayerNorm, no batch norm, no other modules, no hooks), a features extractor
    that only flattens (``FlattenExtractor``, or ``CombinedExtractor`` over Box and MultiBinary spaces that are not
    images), ``th.optim.Adam``/``AdamW`` optimizers with one parameter group, no
    amsgrad/maximize/differentiable/capturable, a float learning rate and an unwrapped ``step``, float32 parameters,
    and the CPU. Everything else is trained by the reference path.

    :param policy: the DDPG model's policy (its actor, critic, their targets and optimizers)
    :return: a short reason, or None
    """
    for name in ("actor", "actor_target", "critic", "critic_target"):
        part = getattr(policy, name)
        cls, base = type(part), Actor if name.startswith("actor") else Critic
        if not isinstance(part, base) or cls.extract_features is not BaseModel.extract_features:
            return f"a {name} that is not {base.__name__}, or overrides extract_features"
        forward = (
            cls.forward is Actor.forward
            if base is Actor
            else cls.q1_forward is Critic.q1_forward and cls.forward is Critic.forward
        )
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
        layers = mlp_layers(list(actor.mu))
        if not layers or layers[-1][1] != "tanh" or any(act is None for _, act in layers[:-1]):
            return "an actor that is not Linear/activation layers ending in tanh"
    for critic in (policy.critic, policy.critic_target):
        # Each of the n_critics Q-networks (clipped double-Q: two), the first being critic.obs_net and critic.q_net
        networks = getattr(critic, "q_networks", None)
        if not networks or networks[0] != (critic.obs_net, critic.q_net) or len(networks) != critic.n_critics:
            return "a critic whose Q-networks are not its q_networks"
        for obs_net, q_net in networks:
            obs_layers = mlp_layers(list(obs_net))
            q_layers = mlp_layers(list(q_net))
            if obs_layers is None or not q_layers or q_layers[-1][1] is not None:
                return "a critic that is not Linear/activation layers"
            if any(act is None for _, act in obs_layers + q_layers[:-1]):
                return "a critic with consecutive Linear layers"
    for optimizer, part in ((policy.actor.optimizer, policy.actor), (policy.critic.optimizer, policy.critic)):
        reason = optimizer_reason(optimizer)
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
