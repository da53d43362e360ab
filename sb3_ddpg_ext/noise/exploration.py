"""
The exploration of a :class:`sb3_ddpg_ext.DDPG`, driven by the model's progress: the noise schedule, parameter noise,
seeding and sizing of the action noise, and its logging.

:class:`ExplorationController` used to live in ``sb3_ddpg_ext.noise``, and models saved by release 0.1.0 name it
there: ``sb3_ddpg_ext.noise.ExplorationController`` still imports (lazily, to keep this module above the noise).
"""

from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.noise import ActionNoise

from sb3_ddpg_ext.common.seeding import ACTION_NOISE_STREAM, PARAM_NOISE_STREAM, seed_sequence
from sb3_ddpg_ext.common.validation import check_schedule_value, is_number
from sb3_ddpg_ext.noise.action import BaseNoise, from_sb3_noise, noise_std
from sb3_ddpg_ext.noise.param import AdaptiveParamNoise
from sb3_ddpg_ext.schedules import Schedule, parse_schedule

__all__ = ["ExplorationController"]


class ExplorationController:
    """
    The exploration of a :class:`sb3_ddpg_ext.DDPG`: applies the noise schedule, runs parameter noise, seeds and
    sizes the action noise, logs. The model holds one as ``model.exploration``; it is saved with the model.

    The action noise itself stays where SB3 keeps it, ``model.action_noise``.

    :param noise_schedule: multiplier of the noise as a function of ``progress_remaining`` (anything
        :func:`sb3_ddpg_ext.schedules.parse_schedule` takes), or None for none
    :param param_noise: an :class:`AdaptiveParamNoise`, a number (its ``target_action_std``), or None
    """

    def __init__(
        self,
        noise_schedule: "float | str | Schedule | Callable[[float], float] | None" = None,
        param_noise: "AdaptiveParamNoise | float | None" = None,
    ):
        self.set_noise_schedule(noise_schedule)
        self.set_param_noise(param_noise)

    def set_noise_schedule(self, noise_schedule: "float | str | Schedule | Callable[[float], float] | None") -> None:
        """
        Replace the noise schedule (``DDPG.load(path, noise_schedule=...)`` comes here too).

        :param noise_schedule: as for the constructor
        """
        self.schedule = None if noise_schedule is None else parse_schedule(noise_schedule)
        self.scale = 1.0 if self.schedule is None else self._scheduled(1.0)

    def set_param_noise(self, param_noise: "AdaptiveParamNoise | float | None") -> None:
        """
        Replace the parameter noise (``DDPG.load(path, param_noise=...)`` comes here too, and through it the Zoo's
        ``--trained-agent``). A number equal to the target of the parameter noise in place keeps it as it is, with
        its adapted std; another number starts a new one.

        :param param_noise: as for the constructor
        """
        current = getattr(self, "param_noise", None)
        if param_noise is None or isinstance(param_noise, AdaptiveParamNoise):
            self.param_noise = param_noise
        elif is_number(param_noise) and current is not None and current.target_action_std == float(param_noise):
            # The same target as the one in place (the Zoo's --trained-agent passes the YAML's value again):
            # keep the adapted perturbation std and the generator, so that training goes on where it stopped
            pass
        elif is_number(param_noise):
            self.param_noise = AdaptiveParamNoise(target_action_std=param_noise)
        else:
            raise TypeError(
                f"param_noise must be an AdaptiveParamNoise, a target action std (number) or None, got {param_noise!r}"
            )

    def _scheduled(self, progress_remaining: float) -> float:
        assert self.schedule is not None
        return check_schedule_value("noise_schedule", self.schedule, progress_remaining)

    def _check_action_noise(self, model: Any) -> None:
        noise = model.action_noise
        if noise is None:
            if self.schedule is not None and self.param_noise is None:
                raise ValueError(
                    f"noise_schedule={self.schedule!r} was given but there is no noise to scale: "
                    "pass action_noise (OUNoise, GaussianNoise or ColoredNoise, or SB3's NormalActionNoise or "
                    "OrnsteinUhlenbeckActionNoise) or param_noise"
                )
            return
        if self.schedule is not None:
            # SB3's Gaussian and OU noise have no scale: scheduled, they become ours (seeded and sized below)
            shape = model.action_space.shape if model.action_space is not None else None
            converted = from_sb3_noise(noise, shape)
            if converted is not noise:
                model.action_noise = noise = converted
        if not isinstance(noise, BaseNoise):
            if self.schedule is not None:
                raise TypeError(
                    f"noise_schedule needs an action noise with a scale: sb3_ddpg_ext.noise's OUNoise, "
                    f"GaussianNoise or ColoredNoise, or SB3's NormalActionNoise or OrnsteinUhlenbeckActionNoise "
                    f"(converted to them); got {noise!r}. Other noises work unscheduled."
                )
            return
        if model.action_space is not None and noise.shape != model.action_space.shape:
            raise ValueError(
                f"the action noise has shape {noise.shape} (its mean) but the action space {model.action_space} has "
                f"shape {model.action_space.shape}: build it with mean=np.zeros({model.action_space.shape})"
            )
        n_envs = model.env.num_envs if model.env is not None else model.n_envs
        if n_envs is not None and noise.n_envs != n_envs:
            if noise.n_envs == 1 or noise._n_envs_from_model:
                noise.set_n_envs(n_envs)
                noise._n_envs_from_model = True
            else:
                raise ValueError(
                    f"the action noise has n_envs={noise.n_envs} but the model has {n_envs} envs: build it with "
                    f"n_envs={n_envs} (or 1, and the model sizes it)"
                )
        if not noise.seeded and model.seed is not None:
            noise.seed(seed_sequence(model.seed, ACTION_NOISE_STREAM))

    def setup(self, model: Any) -> None:
        """
        Check the action noise against the model, seed the noises from the model's seed, make the perturbed actor.

        Called from ``DDPG._setup_model`` (also when loading, where the saved generators are kept).

        :param model: the DDPG model
        """
        self._check_action_noise(model)
        if self.param_noise is not None:
            if not self.param_noise.seeded and model.seed is not None:
                self.param_noise.seed(seed_sequence(model.seed, PARAM_NOISE_STREAM))
            self.param_noise.bind(model.actor)

    def setup_learn(self, model: Any) -> None:
        """
        Before SB3's ``_setup_learn``, at the start of each ``learn`` call: size and seed an action noise set after
        construction; resample the parameter perturbation (SB3 resets the action noise at this point too).

        :param model: the DDPG model
        """
        self._check_action_noise(model)
        if self.param_noise is not None:
            self.param_noise.request_perturbation()

    def progress_remaining(self, model: Any) -> float:
        """
        SB3's progress remaining, ``1 - num_timesteps / total_timesteps``, computed now.

        SB3 updates ``model._current_progress_remaining`` after each step; at the first step of a ``learn`` call it
        still holds the previous call's last value, which this avoids.

        :param model: the DDPG model
        :return: the progress remaining
        """
        total = model._total_timesteps
        return 1.0 - float(model.num_timesteps) / float(total) if total > 0 else 1.0

    def before_action(self, model: Any, learning_starts: int) -> None:
        """
        Set the noise scale from the schedule; parameter noise: adapt, resample. Called before each action.

        :param model: the DDPG model
        :param learning_starts: steps of uniform random actions before the policy acts
        """
        if self.schedule is not None:
            self.scale = self._scheduled(self.progress_remaining(model))
            if isinstance(model.action_noise, BaseNoise):
                model.action_noise.scale = self.scale
        if self.param_noise is not None and model.num_timesteps >= learning_starts:
            self.param_noise.before_action(model, self.scale)

    def uses_perturbed_actor(self, model: Any, learning_starts: int) -> bool:
        """
        :param model: the DDPG model
        :param learning_starts: steps of uniform random actions before the policy acts
        :return: whether the next action comes from the perturbed actor
        """
        return self.param_noise is not None and model.num_timesteps >= learning_starts

    def perturbed_action(
        self, model: Any, action_noise: ActionNoise | None, n_envs: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        The action of the perturbed actor (plus action noise, if any), as SB3's ``_sample_action`` returns it.

        :param model: the DDPG model
        :param action_noise: the action noise to add, or None
        :param n_envs: number of envs
        :return: the action for the env and the scaled action for the replay buffer
        """
        assert self.param_noise is not None and self.param_noise.perturbed_actor is not None
        obs_tensor, _ = model.policy.obs_to_tensor(model._last_obs)
        with th.no_grad():
            scaled_action = self.param_noise.perturbed_actor(obs_tensor).cpu().numpy()
        scaled_action = scaled_action.reshape((n_envs, *model.action_space.shape))
        if action_noise is not None:
            scaled_action = np.clip(scaled_action + action_noise(), -1, 1)
        return model.policy.unscale_action(scaled_action), scaled_action

    def record(self, model: Any) -> None:
        """
        Log the noise: ``rollout/noise_std`` (mean over action dimensions, stationary std for OU, at the current
        scale), ``rollout/noise_scale``; for parameter noise ``rollout/param_noise_std``,
        ``rollout/param_noise_distance`` and ``rollout/param_noise_target``.

        :param model: the DDPG model
        """
        std = noise_std(model.action_noise)
        if std is not None:
            model.logger.record("rollout/noise_std", std)
        if self.schedule is not None:
            model.logger.record("rollout/noise_scale", self.scale)
        if self.param_noise is not None:
            model.logger.record("rollout/param_noise_std", self.param_noise.std)
            model.logger.record("rollout/param_noise_distance", self.param_noise.last_distance)
            model.logger.record("rollout/param_noise_target", self.param_noise.target)

    def __repr__(self) -> str:
        return f"ExplorationController(noise_schedule={self.schedule!r}, param_noise={self.param_noise!r})"
