"""Models saved by release 0.1.0, by the 0.1 layout before 0.2.0's regrouping, and by 0.2.0, load and act identically
(``tests/data/``)."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.noise import AdaptiveParamNoise, GaussianNoise, OUNoise
from sb3_ddpg_ext.persistence.manifest import NoManifestError
from sb3_ddpg_ext.schedules import LinearSchedule

DATA = Path(__file__).parent / "data"


def load_and_check(name: str, **load_kwargs) -> DDPG:
    """Load ``tests/data/<name>.zip`` and check it against ``<name>_expected.npz``: steps, noise scale, actions, the
    next noise draws."""
    expected = np.load(DATA / f"{name}_expected.npz")
    model = DDPG.load(DATA / f"{name}.zip", device="cpu", **load_kwargs)
    assert model.num_timesteps == int(expected["num_timesteps"])
    assert model.action_noise.scale == float(expected["noise_scale"])
    actions, _ = model.predict(expected["observations"], deterministic=True)
    # the same weights give the same actions up to float32 rounding: PyTorch's CPU kernels differ between the machines
    # CI lands on (AVX-512 and AMX on a Xeon, AVX2 on an EPYC), and a Xeon gave one action 2.4e-7 away from the EPYC's
    np.testing.assert_allclose(actions, expected["actions"], rtol=1e-5, atol=1e-6)
    noise = np.stack([model.action_noise() for _ in range(len(expected["noise"]))])
    np.testing.assert_array_equal(noise, expected["noise"])
    return model


def test_release_010_model_loads_and_acts_identically():
    """0.1.0 files have no manifest: DDPG.load refuses them weights-only (the default), unpickles them when told."""
    with pytest.raises(NoManifestError, match="weights_only=False"):
        DDPG.load(DATA / "ddpg_v010.zip")
    model = load_and_check("ddpg_v010", weights_only=False)
    assert model.exploration.schedule == LinearSchedule(1, 0.1)
    assert isinstance(model.action_noise, OUNoise)


def test_release_010_model_trains_on():
    model = DDPG.load(DATA / "ddpg_v010.zip", env=gym.make("Pendulum-v1"), device="cpu", weights_only=False)
    model.learn(60, reset_num_timesteps=False)
    assert model.num_timesteps == 260
    for param in model.policy.parameters():
        assert np.all(np.isfinite(param.detach().numpy()))


# ----- a model saved by the last 0.1 layout (before the regrouping of 0.2.0): its pickles name
# sb3_ddpg_ext.exploration, sb3_ddpg_ext.noise.action and .param; it has a manifest (tests/data/make_v011_fixture.py)
@pytest.mark.parametrize("weights_only", [False, True])
def test_model_saved_before_the_regrouping_loads_and_acts_identically(weights_only):
    model = load_and_check("ddpg_v011", weights_only=weights_only)
    assert isinstance(model.action_noise, GaussianNoise)
    assert isinstance(model.exploration.param_noise, AdaptiveParamNoise)


def test_old_exploration_path_is_the_new_class():
    from sb3_ddpg_ext.exploration import ExplorationController as Old
    from sb3_ddpg_ext.noise.exploration import ExplorationController

    assert Old is ExplorationController


# ----- a model saved by release 0.2.0, before the noise classes kept their own state (get_state/set_state): its
# manifest holds an OU noise with one state per env (tests/data/make_v020_fixture.py)
@pytest.mark.parametrize("weights_only", [False, True])
def test_model_saved_by_release_020_loads_and_acts_identically(weights_only):
    model = load_and_check("ddpg_v020", weights_only=weights_only)
    assert type(model.action_noise) is OUNoise and model.action_noise.n_envs == 2
    assert (model.action_noise.theta, model.action_noise.dt) == (0.2, 0.05)
    assert model.exploration.schedule == LinearSchedule(1, 0.3)
