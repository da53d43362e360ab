"""Actor, critic and policy classes for :class:`sb3_ddpg_ext.DDPG`.

The shapes follow SB3's TD3 policies (``stable_baselines3.td3.policies``) so that code written against SB3's DDPG
keeps working: ``policy.actor``, ``policy.critic``, ``policy.actor_target``, ``policy.critic_target``, each network
with its own features extractor by default, the critic returning a tuple of Q-values and offering ``q1_forward``.

Beyond SB3, the networks take the options of the DDPG paper (Lillicrap et al. 2015):

* ``critic_action_layer``: the hidden layer at whose input the action joins the critic (0: with the observation,
  as SB3 does; 1: at the second hidden layer, as the paper does).
* ``output_layer_init``: draw the output layers' weights and biases uniformly in ``[-x, x]`` (the paper uses 3e-3).
* ``layer_norm``: a ``LayerNorm`` after each hidden linear layer, before the activation.
"""

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    get_actor_critic_arch,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_ddpg_ext.common.validation import check_int


def hidden_layers(
    input_dim: int, net_arch: list[int], activation_fn: type[nn.Module], layer_norm: bool = False
) -> list[nn.Module]:
    """
    Linear -> [LayerNorm] -> activation blocks, one per entry of ``net_arch``.

    SB3's ``create_mlp`` has no layer normalisation option, hence this small builder.

    :param input_dim: size of the input
    :param net_arch: sizes of the hidden layers
    :param activation_fn: activation class
    :param layer_norm: add ``nn.LayerNorm`` after each linear layer
    :return: the modules, to be put in an ``nn.Sequential``
    """
    modules: list[nn.Module] = []
    last = input_dim
    for size in net_arch:
        modules.append(nn.Linear(last, size))
        if layer_norm:
            modules.append(nn.LayerNorm(size))
        modules.append(activation_fn())
        last = size
    return modules


def init_output_layer(layer: nn.Linear, bound: float | None) -> None:
    """
    Initialise a final layer uniformly in ``[-bound, bound]`` (DDPG paper, section 7); ``None`` keeps PyTorch's init.

    :param layer: the output layer
    :param bound: half-width of the uniform distribution
    """
    if bound is None:
        return
    nn.init.uniform_(layer.weight, -bound, bound)
    nn.init.uniform_(layer.bias, -bound, bound)


class Actor(BasePolicy):
    """
    Deterministic actor ``mu(s)`` for DDPG, with a tanh output in [-1, 1].

    :param observation_space: Observation space
    :param action_space: Action space
    :param net_arch: Network architecture
    :param features_extractor: Network to extract features
        (a CNN when using images, a nn.Flatten() layer otherwise)
    :param features_dim: Number of features
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param layer_norm: Layer normalisation after each hidden linear layer
    :param output_layer_init: Half-width of the uniform initialisation of the output layer (None: PyTorch default)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: nn.Module,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        layer_norm: bool = False,
        output_layer_init: float | None = None,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,
        )
        self.net_arch = net_arch
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.layer_norm = layer_norm
        self.output_layer_init = output_layer_init

        action_dim = get_action_dim(self.action_space)
        last_dim = net_arch[-1] if len(net_arch) > 0 else features_dim
        # The hidden layers first, then the output layer: the order in which SB3's create_mlp draws the initial
        # weights, so that a seed gives SB3's DDPG's initial actor
        hidden = hidden_layers(features_dim, net_arch, activation_fn, layer_norm)
        output = nn.Linear(last_dim, action_dim)
        init_output_layer(output, output_layer_init)
        self.mu = nn.Sequential(*hidden, output, nn.Tanh())

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
                layer_norm=self.layer_norm,
                output_layer_init=self.output_layer_init,
            )
        )
        return data

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        features = self.extract_features(obs, self.features_extractor)
        return self.mu(features)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # The DDPG actor is deterministic: ``deterministic`` is ignored, exploration noise is added outside.
        return self(observation)


class Critic(BaseModel):
    """
    Q-value networks ``Q_i(s, a)``: ``n_critics`` networks (DDPG: one; TD3's clipped double-Q: two), the action
    joining each at hidden layer ``action_layer``.

    As SB3's ``ContinuousCritic``: ``forward`` returns a tuple with each network's Q-values (features extracted once),
    so that code written for SB3's DDPG and TD3 (``th.cat(critic(obs, actions), dim=1)``) keeps working;
    ``q1_forward`` returns the first network's, the one the actor follows. The first network keeps release 0.1.0's
    module names (``obs_net``, ``q_net``); network ``i >= 1`` is ``obs_net_i``, ``q_net_i``.

    :param observation_space: Observation space
    :param action_space: Action space
    :param net_arch: Network architecture
    :param features_extractor: Network to extract features
    :param features_dim: Number of features
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param share_features_extractor: Whether the features extractor is shared with the actor; if so the critic's
        loss does not train it (the actor's loss does), as in SB3
    :param action_layer: Index of the hidden layer whose input includes the action: 0 concatenates the action to the
        observation features (SB3), 1 feeds it to the second hidden layer (DDPG paper), ``len(net_arch)`` to the
        output layer
    :param layer_norm: Layer normalisation after each hidden linear layer
    :param output_layer_init: Half-width of the uniform initialisation of the output layer (None: PyTorch default)
    :param n_critics: Number of Q-networks, built one after the other (as SB3's ``ContinuousCritic``, so the same
        seed gives the same initial weights as SB3's TD3)
    """

    features_extractor: BaseFeaturesExtractor
    obs_net: nn.Sequential  # the first Q-network's layers (registered by add_module, with the others')
    q_net: nn.Sequential

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        share_features_extractor: bool = False,
        action_layer: int = 0,
        layer_norm: bool = False,
        output_layer_init: float | None = None,
        n_critics: int = 1,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
        )
        if not 0 <= action_layer <= len(net_arch):
            raise ValueError(
                f"critic action_layer={action_layer} is out of range: the critic has {len(net_arch)} hidden layers "
                f"({net_arch}), so action_layer must be between 0 and {len(net_arch)}"
            )
        action_dim = get_action_dim(self.action_space)
        self.share_features_extractor = share_features_extractor
        self.action_layer = action_layer
        self.n_critics = check_int("n_critics", n_critics, minimum=1)

        # Per network: layers before the action joins (may be empty), then layers taking [hidden, action]
        before, after = net_arch[:action_layer], net_arch[action_layer:]
        joint_dim = (before[-1] if before else features_dim) + action_dim
        self.q_networks: list[tuple[nn.Sequential, nn.Sequential]] = []
        for idx in range(self.n_critics):
            # Layers in input-to-output order, the order of SB3's create_mlp (a seed gives SB3's initial critic)
            obs_net = nn.Sequential(*hidden_layers(features_dim, before, activation_fn, layer_norm))
            hidden = hidden_layers(joint_dim, after, activation_fn, layer_norm)
            output = nn.Linear(after[-1] if after else joint_dim, 1)
            init_output_layer(output, output_layer_init)
            q_net = nn.Sequential(*hidden, output)
            suffix = "" if idx == 0 else f"_{idx}"
            self.add_module(f"obs_net{suffix}", obs_net)
            self.add_module(f"q_net{suffix}", q_net)
            self.q_networks.append((obs_net, q_net))

    def forward(self, obs: PyTorchObs, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        """
        Each network's Q-value of (obs, actions), shape (batch, 1) each.

        :param obs: observations
        :param actions: actions scaled to [-1, 1]
        :return: the Q-values, one tensor per network
        """
        if self.n_critics == 1:  # (a subclass that overrides q1_forward keeps its one-critic forward)
            return (self.q1_forward(obs, actions),)
        features = self._features(obs)
        return tuple(q_net(th.cat([obs_net(features), actions], dim=1)) for obs_net, q_net in self.q_networks)

    def _features(self, obs: PyTorchObs) -> th.Tensor:
        # A shared features extractor is trained by the actor's loss only (as in SB3)
        with th.set_grad_enabled(th.is_grad_enabled() and not self.share_features_extractor):
            return self.extract_features(obs, self.features_extractor)

    def q1_forward(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """
        Q-value of (obs, actions), shape (batch, 1).

        :param obs: observations
        :param actions: actions scaled to [-1, 1]
        :return: the Q-values
        """
        return self.q_net(th.cat([self.obs_net(self._features(obs)), actions], dim=1))


class DDPGPolicy(BasePolicy):
    """
    Policy class (actor, critic and their targets) for DDPG.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The specification of the policy and value networks: a list for both, or
        ``dict(pi=[...], qf=[...])``. Default [400, 300] (the DDPG and TD3 papers), [256, 256] after a CNN.
    :param activation_fn: Activation function
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param n_critics: Number of Q-networks of the critic (default 1, DDPG); 2 with ``min`` over them in the target
        is TD3's clipped double-Q (the ``n_critics`` of SB3's TD3 policies)
    :param share_features_extractor: Whether to share or not the features extractor between the actor and the critic
    :param critic_action_layer: Hidden layer at whose input the action joins the critic (0: SB3, 1: DDPG paper)
    :param layer_norm: Layer normalisation after each hidden linear layer of actor and critic
    :param output_layer_init: Uniform initialisation half-width of the output layers (DDPG paper: 3e-3)
    """

    actor: Actor
    actor_target: Actor
    critic: Critic
    critic_target: Critic

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 1,
        share_features_extractor: bool = False,
        critic_action_layer: int = 0,
        layer_norm: bool = False,
        output_layer_init: float | None = None,
    ):
        n_critics = check_int("n_critics", n_critics, minimum=1)
        if output_layer_init is not None and output_layer_init <= 0:
            raise ValueError(f"output_layer_init must be a positive half-width or None, got {output_layer_init}")
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
            normalize_images=normalize_images,
        )
        if net_arch is None:
            net_arch = [256, 256] if features_extractor_class == NatureCNN else [400, 300]
        actor_arch, critic_arch = get_actor_critic_arch(net_arch)

        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.share_features_extractor = share_features_extractor
        self.critic_action_layer = critic_action_layer
        self.layer_norm = layer_norm
        self.output_layer_init = output_layer_init
        self.n_critics = n_critics
        common = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "activation_fn": activation_fn,
            "normalize_images": normalize_images,
            "layer_norm": layer_norm,
            "output_layer_init": output_layer_init,
        }
        self.actor_kwargs = {**common, "net_arch": actor_arch}
        self.critic_kwargs = {
            **common,
            "net_arch": critic_arch,
            "share_features_extractor": share_features_extractor,
            "action_layer": critic_action_layer,
            "n_critics": n_critics,
        }
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        self.actor = self.make_actor(features_extractor=None)
        self.actor_target = self.make_actor(features_extractor=None)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.actor.optimizer = self.optimizer_class(
            self.actor.parameters(),
            lr=lr_schedule(1),  # type: ignore[call-arg]
            **self.optimizer_kwargs,
        )

        if self.share_features_extractor:
            self.critic = self.make_critic(features_extractor=self.actor.features_extractor)
            self.critic_target = self.make_critic(features_extractor=self.actor_target.features_extractor)
            # The shared extractor is trained through the actor's optimiser only.
            critic_parameters = [p for n, p in self.critic.named_parameters() if "features_extractor" not in n]
        else:
            self.critic = self.make_critic(features_extractor=None)
            self.critic_target = self.make_critic(features_extractor=None)
            critic_parameters = list(self.critic.parameters())
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic.optimizer = self.optimizer_class(
            critic_parameters,
            lr=lr_schedule(1),  # type: ignore[call-arg]
            **self.optimizer_kwargs,
        )

        # Target networks are never trained and always in eval mode
        self.actor_target.set_training_mode(False)
        self.critic_target.set_training_mode(False)
        self.actor_target.requires_grad_(False)
        self.critic_target.requires_grad_(False)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                activation_fn=self.activation_fn,
                n_critics=self.n_critics,
                lr_schedule=self._dummy_schedule,  # not needed to load the policy alone
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
                share_features_extractor=self.share_features_extractor,
                critic_action_layer=self.critic_action_layer,
                layer_norm=self.layer_norm,
                output_layer_init=self.output_layer_init,
            )
        )
        return data

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return Actor(**actor_kwargs).to(self.device)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> Critic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return Critic(**critic_kwargs).to(self.device)

    def forward(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(observation, deterministic=deterministic)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # Deterministic policy: ``deterministic`` is ignored.
        return self.actor(observation)

    def set_training_mode(self, mode: bool) -> None:
        """
        Put the policy in either training or evaluation mode (affects batch norm / dropout).

        SB3 calls this at every step of ``collect_rollouts`` and ``predict``; ``nn.Module.train``'s recursion with
        ``__setattr__``'s checks costs more there than the actor's forward pass, so the same flags are set by
        :func:`_set_training_flags` (modules that override ``train`` or ``set_training_mode`` still get their own).

        :param mode: if true, set to training mode, else set to evaluation mode
        """
        for part in (self.actor, self.critic):
            if type(part).set_training_mode is BaseModel.set_training_mode:
                _set_training_flags(part, mode)
            else:
                part.set_training_mode(mode)
        self.__dict__["training"] = mode


def _set_training_flags(module: nn.Module, mode: bool) -> None:
    """``module.train(mode)``: the same ``training`` flags, set directly where a module keeps ``nn.Module.train``."""
    if type(module).train is not nn.Module.train:
        module.train(mode)
        return
    module.__dict__["training"] = mode
    for child in module._modules.values():
        if child is not None:
            _set_training_flags(child, mode)


MlpPolicy = DDPGPolicy


class CnnPolicy(DDPGPolicy):
    """
    :class:`DDPGPolicy` with a ``NatureCNN`` features extractor by default, for image observations.
    The first six parameters keep SB3's order; the others, as for :class:`DDPGPolicy`, are passed by keyword.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN,
        **kwargs: Any,
    ):
        super().__init__(
            observation_space, action_space, lr_schedule, net_arch, activation_fn, features_extractor_class, **kwargs
        )


class MultiInputPolicy(DDPGPolicy):
    """
    :class:`DDPGPolicy` with a ``CombinedExtractor`` by default, for Dict observation spaces (goal envs, HER).
    The first six parameters keep SB3's order; the others, as for :class:`DDPGPolicy`, are passed by keyword.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        **kwargs: Any,
    ):
        super().__init__(
            observation_space, action_space, lr_schedule, net_arch, activation_fn, features_extractor_class, **kwargs
        )
