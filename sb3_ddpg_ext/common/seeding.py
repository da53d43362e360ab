"""
The seeding rule of a run, one for every algorithm and every entry point (:class:`Seeds`):

* the model: ``seed`` (SB3 seeds its torch, NumPy and Python generators and the training env's action space);
* the training envs: ``seed``, ``seed + 1``, ... (SB3's ``make_vec_env``);
* the evaluation env: ``seed + EVAL_SEED_OFFSET``, so that it never replays a training episode;
* the action noise: its own generator, seeded from ``seed`` on a stream of its own (:func:`seed_sequence` with
  :data:`ACTION_NOISE_STREAM`): :class:`sb3_ddpg_ext.DDPG` derives it from the model's seed itself (and again on
  load), and the SB3 algorithms (TD3) get the same seed from :meth:`Seeds.action_noise`, so the same seed gives the
  same noise whatever the algorithm or the entry point;
* the parameter noise: the same, on :data:`PARAM_NOISE_STREAM`.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ACTION_NOISE_STREAM", "EVAL_SEED_OFFSET", "PARAM_NOISE_STREAM", "Seeds", "seed_sequence"]

#: The evaluation env is seeded with the run's seed plus this (apart from the training envs' seeds).
EVAL_SEED_OFFSET = 10_000
# Distinct streams derived from the model's seed, so that the action noise and the parameter noise do not draw
# the same numbers (and neither draws NumPy's global ones).
ACTION_NOISE_STREAM = 0x0A17
PARAM_NOISE_STREAM = 0x9A2A


def seed_sequence(model_seed: int, stream: int) -> np.random.SeedSequence:
    """
    :param model_seed: the model's seed
    :param stream: :data:`ACTION_NOISE_STREAM` or :data:`PARAM_NOISE_STREAM`
    :return: the seed of that noise stream, derived from the model's seed
    """
    return np.random.SeedSequence(entropy=abs(int(model_seed)), spawn_key=(stream,))


@dataclass(frozen=True)
class Seeds:
    """
    The seeds of one run, all derived from one number (see the module's documentation).

    :param seed: the run's seed
    """

    seed: int

    @property
    def model(self) -> int:
        """Seed of the algorithm (torch, NumPy, Python, the action space)."""
        return self.seed

    @property
    def train_env(self) -> int:
        """Seed of the first training env (the others get the next ones)."""
        return self.seed

    @property
    def eval_env(self) -> int:
        """Seed of the evaluation env."""
        return self.seed + EVAL_SEED_OFFSET

    def action_noise(self, algo_class: type) -> Any:
        """
        Seed to build the action noise with: None for an algorithm that seeds its noise from the model's seed
        itself (``seeds_action_noise = True``, as :class:`sb3_ddpg_ext.DDPG`), the same value computed here for the
        others.

        :param algo_class: the algorithm
        :return: the seed (a NumPy ``SeedSequence``) or None
        """
        if getattr(algo_class, "seeds_action_noise", False):
            return None
        return seed_sequence(self.seed, ACTION_NOISE_STREAM)
