"""
Shared test settings and helpers.

The helpers are plain names, imported with ``from conftest import SMALL, small_model``: pytest's default import mode
puts this folder (which has no ``__init__.py``) on ``sys.path``, and imports this file as the module ``conftest``.
"""

import os
from typing import TYPE_CHECKING

import pytest
import torch as th

if TYPE_CHECKING:
    from sb3_ddpg_ext import DDPG

# The suite runs with pytest-xdist on 2 cores: one torch thread per worker avoids oversubscription.
th.set_num_threads(1)
os.environ.setdefault("MUJOCO_GL", "egl")

#: ``policy_kwargs`` of a small model: two hidden layers of 16 units in actor and critic
SMALL = dict(net_arch=[16, 16])


def small_model(env="Pendulum-v1", **kwargs) -> "DDPG":
    """A small DDPG model (``SMALL`` networks, ``learning_starts=10``, seed 0 unless given) on ``env``."""
    from sb3_ddpg_ext import DDPG  # here, so that collecting a test that does not need it does not import it

    kwargs.setdefault("policy_kwargs", SMALL)
    kwargs.setdefault("learning_starts", 10)
    kwargs.setdefault("seed", 0)
    return DDPG("MlpPolicy", env, **kwargs)


@pytest.fixture(autouse=True)
def _no_tensorboard_leak(tmp_path, monkeypatch):
    """Run each test in its own folder so that logs and saved models never land in the repository."""
    monkeypatch.chdir(tmp_path)
