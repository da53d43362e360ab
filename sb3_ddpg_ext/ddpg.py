"""Deep Deterministic Policy Gradient on SB3's off-policy base."""

import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import (
    DictReplayBufferSamples,
    GymEnv,
    MaybeCallback,
    ReplayBufferSamples,
    Schedule,
)
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update, update_learning_rate
from torch.nn import functional as F

try:  # SB3 >= 2.6 (get_schedule_fn is deprecated there)
    from stable_baselines3.common.utils import FloatSchedule as _as_schedule
except ImportError:  # pragma: no cover - older SB3
    from stable_baselines3.common.utils import get_schedule_fn as _as_schedule  # type: ignore[assignment]

from sb3_ddpg_ext.common import guard
from sb3_ddpg_ext.common.constants import CRITIC_LOSSES, TRAIN_IMPLS  # noqa: F401 (importable from here, as in release 0.1.0)
from sb3_ddpg_ext.common.validation import check_bool
from sb3_ddpg_ext.ddpg_arguments import (  # noqa: F401 (UnsupportedActionSpaceError importable from here)
    ForeignPolicyError,
    UnsupportedActionSpaceError,
    check_action_space,
    check_ddpg_arguments,
    foreign_policy_message,
)
from sb3_ddpg_ext.fast import FastMLPUpdate, UpdateSettings, get_fast_update
from sb3_ddpg_ext.noise import AdaptiveParamNoise
from sb3_ddpg_ext.noise.exploration import ExplorationController
from sb3_ddpg_ext.persistence.manifest import load_weights_only, save_with_manifest
from sb3_ddpg_ext.policies import Actor, CnnPolicy, Critic, DDPGPolicy, MlpPolicy, MultiInputPolicy

SelfDDPG = TypeVar("SelfDDPG", bound="DDPG")

# The aliases into the policy, the batch-norm views and the fast update: rebuilt by _setup_model, never saved
_NOT_SAVED = [
    *("actor", "critic", "actor_target", "critic_target", "_critic_params", "_fast_update", "fast_path_fallback"),
    *(f"{net}_batch_norm_stats{target}" for net in ("actor", "critic") for target in ("", "_target")),
]


class DDPG(OffPolicyAlgorithm):
    """
    Deep Deterministic Policy Gradient (DDPG), a drop-in for ``stable_baselines3.DDPG``.

    Deterministic Policy Gradient: https://proceedings.mlr.press/v32/silver14.pdf
    DDPG Paper: https://arxiv.org/abs/1509.02971

    Unlike SB3, which runs DDPG as TD3 with one critic and the tricks switched off, this class is DDPG itself: one
    critic, no target policy smoothing, no delayed updates. The defaults reproduce SB3's DDPG; the DDPG paper's
    choices (separate learning rates, critic weight decay, the action entering the critic at the second layer,
    small uniform output initialisation) are one argument away, see :mod:`sb3_ddpg_ext.presets`. So are TD3's three
    changes (Fujimoto et al. 2018, https://arxiv.org/abs/1802.09477), with SB3 TD3's names: clipped double-Q
    (``policy_kwargs=dict(n_critics=2)``, at most 100 critics), delayed policy updates (``policy_delay``) and target
    policy smoothing (``target_policy_noise``, ``target_noise_clip``); all three give SB3's TD3 (see
    ``docs/algorithm.rst``).

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy or a ``DDPGPolicy`` subclass)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate for adam optimizer, the same for actor and critic unless
        ``actor_learning_rate`` or ``critic_learning_rate`` is given; it can be a function of the current progress
        remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", in (0, 1])
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (see ``train_freq``).
        Set to ``-1`` means to do as many gradient steps as steps done in the environment during the rollout.
    :param action_noise: the action noise type (None by default), this can help for hard exploration problem.
        Cf ``sb3_ddpg_ext.noise`` and ``stable_baselines3.common.noise``.
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the Q-value network.
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation, see :class:`DDPGPolicy`
        (``net_arch``, ``critic_action_layer``, ``layer_norm``, ``output_layer_init``, ...)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages (such as device or wrappers used), 2 for
        debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
        Setting it to auto, the code will be run on the GPU if possible.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param actor_learning_rate: learning rate of the actor (float or schedule); ``None`` uses ``learning_rate``
        (DDPG paper: 1e-4)
    :param critic_learning_rate: learning rate of the critic (float or schedule); ``None`` uses ``learning_rate``
        (DDPG paper: 1e-3)
    :param critic_weight_decay: L2 weight decay of the critic's optimiser (DDPG paper: 1e-2)
    :param max_grad_norm: clip the gradient norm of actor and critic to this value (None: no clipping)
    :param critic_loss: ``"mse"`` (SB3, the paper) or ``"huber"`` (smooth L1) for the critic's regression
    :param policy_delay: the actor and the target networks are updated once every ``policy_delay`` gradient steps
        (counted on ``_n_updates``, as SB3's TD3); 1 (DDPG) updates them at every step, TD3 uses 2 (at most 1000,
        :data:`sb3_ddpg_ext.ddpg_arguments.MAX_POLICY_DELAY`)
    :param target_policy_noise: std of the Gaussian noise added to the target policy's action in the Bellman target
        (target policy smoothing; TD3: 0.2); 0 (DDPG) adds none and draws no random numbers (at most 10, in units of
        the actor's tanh output: :data:`sb3_ddpg_ext.ddpg_arguments.MAX_TARGET_NOISE`)
    :param target_noise_clip: the target policy noise is clipped to ``[-target_noise_clip, target_noise_clip]``
        (TD3: 0.5, at most 10); only used when ``target_policy_noise > 0``
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param noise_schedule: multiplier of the exploration noise (``action_noise``'s scale, ``param_noise``'s target)
        as a function of ``progress_remaining``: a number, a string such as ``"lin_1_0.1"``, a schedule from
        :mod:`sb3_ddpg_ext.schedules` or a callable. Needs an :class:`sb3_ddpg_ext.noise.OUNoise` or
        :class:`sb3_ddpg_ext.noise.GaussianNoise` (SB3's noise classes work, unscheduled). See ``docs/noise.rst``.
    :param param_noise: adaptive parameter-space noise (Plappert et al. 2018): an
        :class:`sb3_ddpg_ext.noise.AdaptiveParamNoise`, or a number, its target action std; None for none
    :param train_impl: ``"fast"`` (default): the gradient steps run in :mod:`sb3_ddpg_ext.fast` (same algorithm,
        the same numbers to float tolerance, several times faster) whenever the model fits it, else the reference
        path; ``"reference"``: always the plain autograd update of :meth:`train`. See ``docs/performance.rst``.
    :param check_finite: stop training with a :class:`sb3_ddpg_ext.common.errors.NonFiniteError` naming the
        quantity, the update and the env step when a loss, the mean Q-value, a weight, a reward or an observation is
        NaN or infinite (:mod:`sb3_ddpg_ext.common.guard`; no extra device synchronisation per step); False: train on
        regardless
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    #: The action noise's generator is seeded from the model's seed by the class itself (and again on load), by the
    #: rule of :class:`sb3_ddpg_ext.common.seeding.Seeds`
    seeds_action_noise: ClassVar[bool] = True
    policy: DDPGPolicy
    actor: Actor
    actor_target: Actor
    critic: Critic
    critic_target: Critic

    def __init__(
        self,
        policy: str | type[DDPGPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,  # 1e6
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
        *,
        actor_learning_rate: float | Schedule | None = None,
        critic_learning_rate: float | Schedule | None = None,
        critic_weight_decay: float = 0.0,
        max_grad_norm: float | None = None,
        critic_loss: str = "mse",
        policy_delay: int = 1,
        target_policy_noise: float = 0.0,
        target_noise_clip: float = 0.5,
        stats_window_size: int = 100,
        noise_schedule: float | str | Schedule | None = None,
        param_noise: AdaptiveParamNoise | float | None = None,
        train_impl: str = "fast",
        check_finite: bool = True,
    ):
        # Every argument DDPG constrains, checked (sb3_ddpg_ext.ddpg_arguments); NumPy scalars come back as Python
        # numbers, which SB3 gets instead (it refuses some NumPy scalars)
        args = self._check_arguments(locals())
        if env is not None and not isinstance(env, str):  # before SB3's own assertions on the space
            self._check_action_space(env.action_space)
        super().__init__(
            policy,
            env,
            args["learning_rate"],
            args["buffer_size"],
            args["learning_starts"],
            args["batch_size"],
            args["tau"],
            args["gamma"],
            args["train_freq"],
            args["gradient_steps"],
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=args["n_steps"],
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=args["seed"],
            sde_support=False,
            # The action space is checked below with a clearer error than SB3's assertion.
            supported_action_spaces=None,
            support_multi_env=True,
        )
        if isinstance(env, str):  # an env object was checked above; ``DDPG.load`` passes env=None
            self._check_action_space(self.action_space)
        self.actor_learning_rate = args["actor_learning_rate"]
        self.critic_learning_rate = args["critic_learning_rate"]
        self.critic_weight_decay = args["critic_weight_decay"]
        self.max_grad_norm = args["max_grad_norm"]
        self.critic_loss = args["critic_loss"]
        self.policy_delay = args["policy_delay"]
        self.target_policy_noise = args["target_policy_noise"]
        self.target_noise_clip = args["target_noise_clip"]
        self.train_impl = args["train_impl"]
        self.check_finite = check_bool("check_finite", check_finite)
        # Noise schedule, parameter noise, seeding and sizing of the action noise (sb3_ddpg_ext.noise.exploration)
        self.exploration = ExplorationController(noise_schedule, param_noise)

        if _init_setup_model:
            self._setup_model()

    # The argument checks live in sb3_ddpg_ext.ddpg_arguments (on top of sb3_ddpg_ext.common.validation's rules)
    _check_arguments = staticmethod(check_ddpg_arguments)
    _check_action_space = staticmethod(check_action_space)

    def _setup_model(self) -> None:
        # The constructor's checks again, on the attributes: DDPG.load sets them from the saved data and its keyword
        # arguments without calling the constructor with them
        self.__dict__.update(self._check_arguments(vars(self)))
        if self.batch_size > self.buffer_size:
            # Not an error: SB3's buffers sample with replacement, and SB3's own test suite builds such models
            # (buffer_size=100 with the default batch of 256), which a drop-in must accept.
            warnings.warn(
                f"batch_size={self.batch_size} is larger than buffer_size={self.buffer_size}: every batch repeats "
                "transitions (the buffer samples with replacement); check that this is what you want",
                UserWarning,
                stacklevel=3,
            )
        super()._setup_model()
        self._create_aliases()
        self.actor_lr_schedule = _as_schedule(
            self.learning_rate if self.actor_learning_rate is None else self.actor_learning_rate
        )
        self.critic_lr_schedule = _as_schedule(
            self.learning_rate if self.critic_learning_rate is None else self.critic_learning_rate
        )
        # The policy built its optimisers with ``learning_rate``; give each its own rate, and the critic its decay.
        update_learning_rate(self.actor.optimizer, self.actor_lr_schedule(1.0))
        update_learning_rate(self.critic.optimizer, self.critic_lr_schedule(1.0))
        for group in self.critic.optimizer.param_groups:
            group["weight_decay"] = self.critic_weight_decay
        # The parameters the critic's optimiser trains: frozen during the actor's step so that the actor's loss
        # puts no gradient into them (a shared features extractor is the actor's to train).
        self._critic_params = [p for group in self.critic.optimizer.param_groups for p in group["params"]]
        # Running mean and var of batch norm layers, copied to the targets (SB3 GH issue #996)
        self.actor_batch_norm_stats = get_parameters_by_name(self.actor, ["running_"])
        self.critic_batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self.actor_batch_norm_stats_target = get_parameters_by_name(self.actor_target, ["running_"])
        self.critic_batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])
        # Built by the first fast train() call for these modules (sb3_ddpg_ext.fast), never saved
        self._fast_update: FastMLPUpdate | None = None
        self.fast_path_fallback: str | None = None
        # DDPG.load(path, **kwargs) sets its keyword arguments as attributes before calling this: give the two the
        # exploration controller holds to it (else they would be attributes nothing reads)
        if "noise_schedule" in self.__dict__:
            self.exploration.set_noise_schedule(self.__dict__.pop("noise_schedule"))
        if "param_noise" in self.__dict__:
            self.exploration.set_param_noise(self.__dict__.pop("param_noise"))
        # Check and size the action noise, seed it from ``seed`` (a loaded noise keeps its generator's state)
        self.exploration.setup(self)

    def _create_aliases(self) -> None:
        if not all(hasattr(self.policy, name) for name in ("actor", "actor_target", "critic", "critic_target")):
            raise ForeignPolicyError(foreign_policy_message(self.policy_class))
        self.actor = self.policy.actor
        self.actor_target = self.policy.actor_target
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer | None = None) -> None:
        """
        Set the actor's and the critic's learning rates from their schedules at the current progress.

        :param optimizers: ignored (kept for SB3's signature): the actor and critic optimisers are always updated
        """
        progress = self._current_progress_remaining
        actor_lr, critic_lr = self.actor_lr_schedule(progress), self.critic_lr_schedule(progress)
        self.logger.record("train/learning_rate", self.lr_schedule(progress))
        self.logger.record("train/actor_learning_rate", actor_lr)
        self.logger.record("train/critic_learning_rate", critic_lr)
        update_learning_rate(self.actor.optimizer, actor_lr)
        update_learning_rate(self.critic.optimizer, critic_lr)

    def _critic_loss_fn(self, current_q: th.Tensor, target_q: th.Tensor) -> th.Tensor:
        if self.critic_loss == "huber":
            return F.smooth_l1_loss(current_q, target_q)
        return F.mse_loss(current_q, target_q)

    @th.no_grad()
    def compute_target_q(self, data: ReplayBufferSamples | DictReplayBufferSamples) -> th.Tensor:
        """
        Bellman target ``r + gamma^n * (1 - done) * min_i Q'_i(s', a')``, computed without gradients, with
        ``a' = mu'(s')`` or, with target policy smoothing, ``a' = clip(mu'(s') + clip(eps, -c, c), -1, 1)``,
        ``eps ~ N(0, target_policy_noise)`` (drawn as SB3's TD3 draws it). With one critic, ``Q'(s', mu'(s'))``.

        The buffer's ``dones`` are true terminations only: SB3's buffers record a time-limit truncation as not done
        (``handle_timeout_termination``), so we bootstrap past truncations and never past a terminal state.

        :param data: a batch sampled from the replay buffer
        :return: the targets, shape (batch, 1)
        """
        # For n-step replay the discount is gamma**n (unless the episode ended earlier)
        discounts = data.discounts if data.discounts is not None else self.gamma
        next_actions = self.actor_target(data.next_observations)
        if self.target_policy_noise > 0:  # (no draw at all without smoothing: DDPG's random numbers stay DDPG's)
            noise = data.actions.clone().normal_(0, self.target_policy_noise)
            noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
            next_actions = (next_actions + noise).clamp(-1, 1)
        # Clipped double-Q: the smallest of the target critics' values (the only one's with one critic)
        next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
        next_q = next_q.min(dim=1, keepdim=True).values
        return data.rewards + (1 - data.dones) * discounts * next_q

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """
        Run ``gradient_steps`` DDPG updates on minibatches from the replay buffer.

        The update below, top to bottom, is the reference. With ``train_impl="fast"`` (the default) the same update
        runs in :class:`sb3_ddpg_ext.fast.FastMLPUpdate` when the model fits it (MLP networks, Adam; see
        :func:`sb3_ddpg_ext.fast.unsupported_reason`): the same numbers to float tolerance, on flat buffers without
        autograd. Both log the same keys; ``fast_path_fallback`` holds why the last call could not use the fast
        path (None if it could or was not asked).

        With ``policy_delay > 1`` the actor step and the soft updates run only on every ``policy_delay``-th gradient
        step (SB3's TD3); with several critics each is regressed to the same target and their losses summed.

        :param gradient_steps: number of gradient steps
        :param batch_size: minibatch size
        """
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        self._update_learning_rate()
        assert self.replay_buffer is not None

        # --- The fast path: this update, step for step, in sb3_ddpg_ext.fast -------------------------------------
        fast = self._fast_path() if gradient_steps > 0 else None
        if fast is not None:
            settings = UpdateSettings(
                gamma=self.gamma, tau=self.tau, max_grad_norm=self.max_grad_norm, huber=self.critic_loss == "huber",
                policy_delay=self.policy_delay, target_policy_noise=self.target_policy_noise,
                target_noise_clip=self.target_noise_clip,
            )  # fmt: skip
            # (critic loss, actor loss or None, each critic's mean Q), each the mean over the gradient steps
            buffer, vec_normalize = self.replay_buffer, self._vec_normalize_env
            means = fast.train(buffer, gradient_steps, batch_size, settings, vec_normalize, n_updates=self._n_updates)
            self._n_updates += gradient_steps
            self._record_update(*means)
            return

        # --- The reference path: autograd and optimizer.step() ------------------------------------------------------
        actor_losses: list[float] = []
        critic_losses: list[float] = []
        q_means: list[list[float]] = []  # per step, each critic's mean Q(s, a)
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            target_q = self.compute_target_q(data)

            # Critic step: each critic regressed to the one target, their losses summed (SB3's TD3)
            current_q = self.critic(data.observations, data.actions)
            critic_loss = sum(self._critic_loss_fn(q, target_q) for q in current_q)
            assert isinstance(critic_loss, th.Tensor)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            if self.max_grad_norm is not None:
                th.nn.utils.clip_grad_norm_(self._critic_params, self.max_grad_norm)
            self.critic.optimizer.step()
            critic_losses.append(critic_loss.item())
            q_means.append([q.mean().item() for q in current_q])

            # Delayed policy updates: the actor and the targets only every policy_delay gradient steps
            if self._n_updates % self.policy_delay != 0:
                continue

            # Actor step: maximise Q(s, mu(s)) with the critic frozen, so no gradient reaches the critic's weights
            for param in self._critic_params:
                param.requires_grad_(False)
            actor_loss = -self.critic.q1_forward(data.observations, self.actor(data.observations)).mean()
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            if self.max_grad_norm is not None:
                th.nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
            self.actor.optimizer.step()
            for param in self._critic_params:
                param.requires_grad_(True)

            # Soft update of the targets; batch norm statistics are copied
            polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
            polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
            polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
            actor_losses.append(actor_loss.item())

        actor_loss_mean = float(np.mean(actor_losses)) if actor_losses else None
        self._record_update(float(np.mean(critic_losses)), actor_loss_mean, np.mean(q_means, axis=0).tolist())

    def _fast_path(self) -> FastMLPUpdate | None:
        """The fast update of the last call if it still backs the policy, else a new one, else None (and why)."""
        if self.train_impl != "fast":
            return None
        fast, reason = get_fast_update(self.policy, self._fast_update)
        if reason is not None and reason != self.fast_path_fallback and self.verbose >= 1:
            print(f"DDPG trains with the reference update (train_impl='fast' does not apply: {reason})")
        self._fast_update, self.fast_path_fallback = fast, reason
        return fast

    def _record_update(self, critic_loss: float, actor_loss: float | None, q_means: list[float]) -> None:
        """
        Log the update's losses and mean Q-value (``train/q_mean``: the first critic's); with several critics also
        ``train/q1_mean``, ``train/q2_mean``... and ``train/q_gap`` (mean of Q1 - Q2). ``actor_loss`` is None when
        no step of the call updated the actor (``policy_delay``), and then not logged, as SB3's TD3. With
        ``check_finite``, stop on a value that is not finite.
        """
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        values = {"the critic loss": critic_loss, "the actor loss": actor_loss, "the mean Q-value": q_means[0]}
        if actor_loss is not None:
            self.logger.record("train/actor_loss", actor_loss)
        self.logger.record("train/critic_loss", critic_loss)
        self.logger.record("train/q_mean", q_means[0])
        if len(q_means) > 1:
            for i, q_mean in enumerate(q_means, start=1):
                self.logger.record(f"train/q{i}_mean", q_mean)
                values[f"the mean Q-value of critic {i}"] = q_mean
            self.logger.record("train/q_gap", q_means[0] - q_means[1])
        if self.check_finite:
            checked = {quantity: value for quantity, value in values.items() if value is not None}
            guard.check_update(checked, self._n_updates, self.num_timesteps)

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        # A NaN reward or observation would make every weight NaN at the next update: stop before it is stored
        if self.check_finite:
            guard.check_transition(reward, new_obs, self._n_updates, self.num_timesteps)
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def learn(
        self: SelfDDPG,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DDPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfDDPG:
        super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
        if self.check_finite:  # the last update's weights, which no later loss has seen
            guard.check_weights(self.policy, self._n_updates, self.num_timesteps)
        return self

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        self.exploration.setup_learn(self)
        return super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        # The schedule sets the noise scale; with parameter noise the perturbed actor acts
        # (sb3_ddpg_ext.noise.exploration)
        self.exploration.before_action(self, learning_starts)
        if self.exploration.uses_perturbed_actor(self, learning_starts):
            return self.exploration.perturbed_action(self, action_noise, n_envs)
        # Once learning has started, the fast path's actor forward (same actions, without predict()'s overhead)
        # where it applies; before that, and where it does not, SB3's
        fast = self._fast_update if self.train_impl == "fast" else None
        if fast is not None and self.num_timesteps >= learning_starts:
            sampled = fast.sample_action(self.policy, self._last_obs, action_noise, n_envs)
            if sampled is not None:
                return sampled
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def dump_logs(self) -> None:
        self.exploration.record(self)  # rollout/noise_std, rollout/noise_scale, rollout/param_noise_*
        super().dump_logs()

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), *_NOT_SAVED]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        return state_dicts, []

    def save(self, path: Any, exclude: Any = None, include: Any = None) -> None:
        """
        SB3's ``save`` (a zip SB3's ``load`` reads), plus ``manifest.json``, the model in plain JSON, from which
        ``load(path, weights_only=True)`` rebuilds it without unpickling (:mod:`sb3_ddpg_ext.persistence.manifest`).

        :param path: the file (``.zip`` added when it has no suffix) or a writable file object
        :param exclude: attributes to leave out of ``data``, beyond the default ones
        :param include: attributes to save in ``data`` although excluded by default
        """
        save_with_manifest(
            self,
            path,
            lambda buffer: super(DDPG, self).save(buffer, exclude=exclude, include=include),
            exclude=exclude,
            include=include,
        )

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfDDPG],
        path: Any,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        weights_only: bool = True,
        **kwargs: Any,
    ) -> SelfDDPG:
        """
        **Weights-only by default** (as ``torch.load`` since PyTorch 2.6): a rebuild from the file's manifest through
        the constructor (every value passes its checks), tensors read with ``torch.load(..., weights_only=True)``:
        nothing is unpickled, and the model acts as the saved one (same ``predict``, same next noise draws). With
        ``weights_only=False``, SB3's ``load``, which **unpickles** the file's ``data`` (a file made to do so runs
        code: only for files you trust), as needed for SB3's own DDPG/TD3 zips and files of sb3-ddpg-ext 0.1, which
        have no manifest. Parameters as SB3's ``load``, and:

        :param custom_objects: values that replace those of the attributes the file's ``data`` holds (and only
            those), as SB3's ``load`` has them; weights-only too, where they replace the manifest's values
        :param weights_only: rebuild from the manifest (default); a file without one raises
            :class:`sb3_ddpg_ext.persistence.manifest.NoManifestError`, a ``ValueError`` naming ``weights_only=False``;
            a file that asks for more than it holds, or does not match its own spaces, raises
            :class:`sb3_ddpg_ext.persistence.manifest.ModelFileError`
        :param kwargs: attributes to change (``gamma``, ``noise_schedule``...), checked as the constructor's arguments
        """
        if weights_only:
            return load_weights_only(  # type: ignore[no-any-return]
                cls, path, env, device, custom_objects, print_system_info, force_reset, **kwargs
            )
        try:
            return super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
        except ForeignPolicyError as error:  # SAC's zip, say: named with the file
            raise ForeignPolicyError(f"{path}: {error}") from None
