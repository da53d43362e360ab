"""
Safe reading of RL Zoo-format hyperparameter files, and the safe parser of Python-literal strings they contain.

A Zoo-format file maps environment ids (or ``default``) to entries of hyperparameters::

    Pendulum-v1:
      n_timesteps: 20000
      policy: 'MlpPolicy'
      noise_type: 'normal'
      noise_std: 0.1
      actor_learning_rate: !!float 1e-3
      policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"

The RL Zoo evaluates strings such as ``policy_kwargs`` with Python's ``eval``. This reader never does: strings are
parsed by :func:`safe_eval`, which accepts literals (numbers, strings, booleans, ``None``, lists, tuples, dicts),
``dict(key=value, ...)`` and a fixed list of names (:data:`SAFE_NAMES`: activation functions, optimisers, replay
buffers, features extractors, schedules). Anything else (calls, attribute access outside that list, lambdas,
operators, comprehensions, subscripts) is rejected with a :class:`HyperparamsError` that names the file, the env entry
and the key, and nothing is executed. YAML tags that build Python objects (``!!python/...``) are rejected too.

Every key is checked: an unknown key, a value of the wrong type or out of range, and an unknown env id are errors
naming where they are. Numbers, booleans and choices are checked by :mod:`sb3_ddpg_ext.common.validation`, as the
constructor's arguments are: the same ranges and messages whether a value comes from a file or from code.
:func:`read_hyperparams` returns an :class:`EntryConfig`, which builds the envs, the action noise and the model the
same way for every entry point of the package (``train``, ``compare``, ``tune``, the Zoo hand-over).

The package's modules, each importing only those above it in this list (and :mod:`sb3_ddpg_ext.literals`, below
them all: the safe parser :func:`safe_eval` and the names it knows, :data:`SAFE_NAMES`):

* :mod:`~sb3_ddpg_ext.config.yaml_io`: reading a file safely (:func:`load_hyperparams_file`);
* :mod:`~sb3_ddpg_ext.config.envs`: env ids (:func:`ensure_env_registered`, :func:`missing_env_dependency`);
* :mod:`~sb3_ddpg_ext.config.fields`: the checks of single keys;
* :mod:`~sb3_ddpg_ext.config.entry`: :class:`EntryConfig` (``ZooConfig`` in 0.2.0) and :func:`parse_entry`;
* :mod:`~sb3_ddpg_ext.config.reader`: :func:`read_hyperparams`, :func:`select_entry` and :func:`check_file`;
* :mod:`~sb3_ddpg_ext.config.space`: the search space over entries, ``tune``'s and the Zoo's ``-optimize``'s (not
  imported here).

:class:`HyperparamsError` lives in :mod:`sb3_ddpg_ext.common.errors`, below all of them.
"""

from sb3_ddpg_ext.common.constants import NOISE_TYPES as NOISE_TYPES
from sb3_ddpg_ext.common.errors import HyperparamsError
from sb3_ddpg_ext.config.entry import EntryConfig, ZooConfig, parse_entry
from sb3_ddpg_ext.config.envs import ENV_PACKAGES as ENV_PACKAGES
from sb3_ddpg_ext.config.envs import ensure_env_registered, missing_env_dependency
from sb3_ddpg_ext.config.fields import ALLOWED_MODULES as ALLOWED_MODULES
from sb3_ddpg_ext.config.fields import ENV_KEYS
from sb3_ddpg_ext.config.reader import check_file, read_hyperparams, select_entry
from sb3_ddpg_ext.config.yaml_io import DEFAULT_HYPERPARAMS, default_hyperparams_path, load_hyperparams_file
from sb3_ddpg_ext.config.yaml_io import HYPERPARAMS_DIR as HYPERPARAMS_DIR
from sb3_ddpg_ext.config.yaml_io import MAX_FILE_BYTES as MAX_FILE_BYTES
from sb3_ddpg_ext.config.yaml_io import MAX_YAML_NODES as MAX_YAML_NODES
from sb3_ddpg_ext.literals.safe_eval import MAX_EXPRESSION_CHARS as MAX_EXPRESSION_CHARS
from sb3_ddpg_ext.literals.safe_eval import MAX_EXPRESSION_DEPTH as MAX_EXPRESSION_DEPTH
from sb3_ddpg_ext.literals.safe_eval import safe_eval
from sb3_ddpg_ext.literals.safe_names import SAFE_NAMES

__all__ = [
    "DEFAULT_HYPERPARAMS",
    "ENV_KEYS",
    "SAFE_NAMES",
    "EntryConfig",
    "HyperparamsError",
    "ZooConfig",
    "check_file",
    "default_hyperparams_path",
    "ensure_env_registered",
    "load_hyperparams_file",
    "missing_env_dependency",
    "parse_entry",
    "read_hyperparams",
    "safe_eval",
    "select_entry",
]
