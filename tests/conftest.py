"""Shared test settings."""

import os

import pytest
import torch as th

# The suite runs with pytest-xdist on 2 cores: one torch thread per worker avoids oversubscription.
th.set_num_threads(1)
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(autouse=True)
def _no_tensorboard_leak(tmp_path, monkeypatch):
    """Run each test in its own folder so that logs and saved models never land in the repository."""
    monkeypatch.chdir(tmp_path)
