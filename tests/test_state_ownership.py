"""
State kept by its owners (issue 29): the model file's code (``sb3_ddpg_ext/persistence/``) asks each noise for its
state through ``get_params``/``get_state``/``set_state`` and never reads or writes another class's private attributes,
so that a rename inside ``sb3_ddpg_ext/noise/`` cannot break saved models silently.

The rule, read from the source with ``ast``: no attribute ``x._name`` (nor ``getattr``/``setattr``/``hasattr``/
``delattr`` of a literal ``"_name"``, nor of an f-string starting with ``_``) on anything but ``self``/``cls``, except

* SB3's own private members of its algorithms (class members and instance attributes of a ``stable_baselines3.TD3``:
  ``_last_obs``, ``_n_updates``, ``_setup_model``, ``_excluded_save_params``...), which the manifest records as SB3's
  own ``save`` does; those our noise classes also use are not allowed by this;
* the parameters of SB3's ``NormalActionNoise``/``OrnsteinUhlenbeckActionNoise`` (``_mu``, ``_sigma``, ``_theta``,
  ``_dt``; SB3 has no public accessors), inside ``_state._sb3_noise_fields`` only;
* module-private names of persistence's own modules (``_codec._helper``), none at present.
"""

import ast
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import TD3
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

import sb3_ddpg_ext
from sb3_ddpg_ext.noise import AdaptiveParamNoise, ColoredNoise, GaussianNoise, OUNoise, PinkNoise

PACKAGE = Path(sb3_ddpg_ext.__file__).parent
SB3_NOISE_FIELDS = frozenset(("_mu", "_sigma", "_theta", "_dt"))
SB3_NOISE_READER = "_sb3_noise_fields"
ACCESSORS = ("getattr", "setattr", "hasattr", "delattr")


def is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def own_private_names() -> set[str]:
    """The private attributes the noise classes set on themselves (``self._x = ...``)."""
    names = set()
    for path in (PACKAGE / "noise").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "self":
                if is_private(node.attr) and isinstance(node.ctx, ast.Store):
                    names.add(node.attr)
    return names


def sb3_private_names() -> set[str]:
    """Private members of SB3's algorithms (a TD3 instance and its class), less those our noise classes use."""
    model = TD3("MlpPolicy", gym.make("Pendulum-v1"), learning_starts=0, policy_kwargs=dict(net_arch=[4]))
    names = {name for name in (*dir(type(model)), *vars(model)) if is_private(name)}
    return names - own_private_names()


def private_accesses(source: str, allowed: set[str], module_names: dict[str, set[str]]) -> list[str]:
    """Each private attribute ``source`` reads or writes outside the rule, as ``line: text``."""
    tree = ast.parse(source)
    found = []

    def visit(node: ast.AST, function: str | None) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            function = node.name
        name, owner = None, None
        if isinstance(node, ast.Attribute):
            name, owner = node.attr, node.value
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ACCESSORS:
            if len(node.args) >= 2 and isinstance(node.args[1], ast.Constant) and isinstance(node.args[1].value, str):
                name, owner = node.args[1].value, node.args[0]
            elif len(node.args) >= 2 and isinstance(node.args[1], ast.JoinedStr):
                first = node.args[1].values[0] if node.args[1].values else None
                if isinstance(first, ast.Constant) and str(first.value).startswith("_"):
                    name, owner = "_" + "{...}", node.args[0]
        if name is not None and owner is not None and is_private(name):
            base = owner.id if isinstance(owner, ast.Name) else None
            ok = (
                base in ("self", "cls")
                or name in allowed
                or (name in SB3_NOISE_FIELDS and function == SB3_NOISE_READER)
                or (base in module_names and name in module_names[base])
            )
            if not ok:
                found.append(f"{node.lineno}: {ast.unparse(node)}")
        for child in ast.iter_child_nodes(node):
            visit(child, function)

    visit(tree, None)
    return found


def persistence_modules() -> dict[str, set[str]]:
    """Each persistence module's name and its module-level names."""
    modules = {}
    for path in (PACKAGE / "persistence").glob("*.py"):
        tree = ast.parse(path.read_text())
        names = {node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}
        names |= {t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets if hasattr(t, "id")}
        modules[path.stem] = names
    return modules


def test_persistence_reads_no_private_attribute_of_another_class():
    allowed = sb3_private_names()
    modules = persistence_modules()
    offences = {
        path.name: found
        for path in sorted((PACKAGE / "persistence").glob("*.py"))
        if (found := private_accesses(path.read_text(), allowed, modules))
    }
    assert offences == {}, "ask the object for its state (get_state/set_state) instead"


def test_the_rule_catches_what_it_is_for():
    """The scan finds the accesses 0.2.0's manifest code made, and allows SB3's algorithm internals."""
    allowed = sb3_private_names()
    assert {"_last_obs", "_n_updates", "_setup_model", "_current_progress_remaining"} <= allowed
    assert not {"_rng", "_state", "_scale", "_mu", "_sigma", "_theta", "_sequences", "_steps"} & allowed
    source = """
def encode(noise, model):
    a = noise._rng
    noise._state = a
    setattr(noise, f"_{key}", 1)
    b = getattr(noise, "_perturb_pending")
    c = noise._mu
    return model._last_obs, self._private, noise.get_state()

def _sb3_noise_fields(noise):
    return noise._mu, noise._theta, noise._rng
"""
    found = private_accesses(source, allowed, {})
    assert [line.split(": ", 1)[1] for line in found] == [
        "noise._rng",
        "noise._state",
        "setattr(noise, f'_{key}', 1)",
        "getattr(noise, '_perturb_pending')",
        "noise._mu",
        "noise._rng",
    ]


def test_sb3_noise_fields_are_sb3s():
    """What the allow-list names for SB3's noise is where SB3 keeps it (a new SB3 renaming them fails here)."""
    normal = NormalActionNoise(np.zeros(1), np.ones(1))
    ou = OrnsteinUhlenbeckActionNoise(np.zeros(1), np.ones(1))
    assert all(hasattr(normal, name) for name in ("_mu", "_sigma"))
    assert all(hasattr(ou, name) for name in SB3_NOISE_FIELDS)


@pytest.mark.parametrize(
    "noise",
    [
        GaussianNoise(np.zeros(2), 0.2, n_envs=2, seed=0),
        OUNoise(np.zeros(2), 0.2, theta=0.3, dt=0.1, initial_noise=0.05, n_envs=2, seed=0),
        ColoredNoise(np.zeros(2), 0.2, beta=0.5, horizon=7, n_envs=2, seed=0),
        PinkNoise(np.zeros(2), 0.2, horizon=7, n_envs=2, seed=0),
    ],
    ids=lambda noise: type(noise).__name__,
)
def test_every_action_noise_is_rebuilt_from_its_params_and_state(noise):
    for _ in range(9):
        noise()
    noise.reset([1])
    noise.scale = 0.4
    copy = type(noise)(**noise.get_params())
    copy.set_state(noise.get_state())
    np.testing.assert_array_equal(np.stack([copy() for _ in range(12)]), np.stack([noise() for _ in range(12)]))
    plain = (bool, int, float, str, type(None), np.ndarray, dict)
    assert all(isinstance(value, plain) for value in {**noise.get_params(), **noise.get_state()}.values())


def test_param_noise_keeps_its_own_state():
    noise = AdaptiveParamNoise(initial_std=0.05, adaptation_interval=3, seed=1)
    noise.adapt(0.5)
    copy = AdaptiveParamNoise(**noise.get_params())
    copy.set_state(noise.get_state())
    assert copy.get_state()["std"] == noise.get_state()["std"] and copy.generator.random() == noise.generator.random()
    with pytest.raises(ValueError, match="std must be positive, got 0"):
        copy.set_state({**noise.get_state(), "std": 0.0})
    with pytest.raises(ValueError, match="lacks the keys"):
        copy.set_state({"std": 0.1})
