"""
What the Zoo hand-over checks before the Zoo's scripts run (:mod:`sb3_ddpg_ext.zoo` calls these): the entry the Zoo
will read, for every algorithm, with the package's safe reader; a stored trial's parameters; and the files the Zoo
would unpickle or read with PyYAML's unsafe loader (model zips of other algorithms, a run folder's ``config.yml``,
``args.yml`` and ``vecnormalize.pkl``), which need ``--unsafe-pickle``.
"""

import argparse
import importlib
from pathlib import Path
from typing import Any

import yaml

from sb3_ddpg_ext.config import HyperparamsError, ensure_env_registered, safe_eval
from sb3_ddpg_ext.ddpg import DDPG

__all__ = ["ALGO_KEY", "UNSAFE_PICKLE", "check_train_arguments"]

#: The key of the algorithm in the Zoo's tables, its log folders (``logs/ddpg_ext/``) and its hyperparameter file.
ALGO_KEY = "ddpg_ext"
#: Our flag that lets the Zoo's scripts unpickle files (removed before the arguments reach the Zoo).
UNSAFE_PICKLE = "--unsafe-pickle"


def peek_arguments(arguments: list[str]) -> argparse.Namespace:
    """The few Zoo arguments this module looks at, parsed the way the Zoo parses them."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo")
    parser.add_argument("--env")
    parser.add_argument("-conf", "--conf-file")
    parser.add_argument("-params", "--hyperparams", nargs="+")
    parser.add_argument("--env-kwargs", nargs="+")
    parser.add_argument("--eval-env-kwargs", nargs="+")
    parser.add_argument("--gym-packages", nargs="+", default=[])
    parser.add_argument("--storage")
    parser.add_argument("--study-name")
    parser.add_argument("--trial-id", type=int)
    parser.add_argument("-i", "--trained-agent", default="")
    return parser.parse_known_args(arguments)[0]


def _parse_store_dict(option: str, values: list[str] | None) -> dict[str, Any]:
    """``key:value`` pairs as the Zoo's ``StoreDict`` reads them, values parsed safely instead of ``eval``-ed."""
    result: dict[str, Any] = {}
    for item in values or []:
        key, _, text = item.partition(":")
        try:
            result[key] = safe_eval(text)
        except ValueError as error:
            raise HyperparamsError(f"{error}", file=f"command line {option}", key=key) from None
    return result


def _zoo_entry_name(entries: dict[str, Any], env_id: str, file: str) -> str:
    """The entry the Zoo's ``read_hyperparameters`` takes: the env's, ``atari`` for Atari envs, ``default``."""
    import gymnasium as gym

    if env_id in entries:
        return env_id
    entry_point = str(getattr(gym.envs.registry.get(env_id), "entry_point", ""))
    if "AtariEnv" in entry_point and "atari" in entries:
        return "atari"
    if "default" in entries:
        return "default"
    raise HyperparamsError(f"no entry for {env_id!r} (nor 'atari' nor 'default')", file=file)


def _study_params(storage: str, study_name: str, trial_id: int, algo: str) -> dict[str, Any]:
    """A stored trial's parameters, converted as the Zoo converts them (they are checked by the caller)."""
    import optuna
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_CONVERTER

    from sb3_ddpg_ext.distributed import StorageError, storage_url

    try:
        if storage.endswith(".log"):
            from optuna.storages.journal import JournalFileBackend

            backend = JournalFileBackend(storage)
            study = optuna.load_study(storage=optuna.storages.JournalStorage(backend), study_name=study_name)
        else:
            study = optuna.load_study(storage=storage_url(storage, "."), study_name=study_name)
        params = dict(study.trials[trial_id].params)
    except (KeyError, IndexError) as error:
        raise HyperparamsError(f"no trial {trial_id} in study {study_name!r}: {error}", file=storage) from None
    except StorageError as error:
        raise HyperparamsError(str(error), file=storage) from None
    except Exception as error:  # sqlalchemy's connection errors and friends: one line, no traceback
        raise HyperparamsError(f"cannot read study {study_name!r}: {error}".splitlines()[0], file=storage) from None
    converter = HYPERPARAMS_CONVERTER.get(algo)
    try:
        return dict(converter(params)) if converter is not None else params
    except HyperparamsError as error:  # a stored value the search space cannot have
        source = f"trial {trial_id} of study {study_name!r} in {storage}"
        raise HyperparamsError(error.message, file=source, key=error.key) from None


def check_train_arguments(arguments: list[str]) -> None:
    """
    Check, with the safe reader, everything the Zoo's train would ``eval`` or import: the entry of the YAML file it
    will read (``--conf-file``, or the Zoo's own file of the algorithm; the env's entry, ``atari`` or ``default``,
    as the Zoo chooses), a stored trial's parameters (``--storage ... --study-name ... --trial-id N``), and the
    ``--hyperparams``/``--env-kwargs`` values, for every algorithm (not only ``ddpg_ext``).

    :param arguments: the train script's arguments (after our defaults)
    :raises HyperparamsError: naming the file (or the option, or the study), the entry and the key
    """
    from rl_zoo3.utils import ALGOS

    from sb3_ddpg_ext.config import load_hyperparams_file, parse_entry

    peek = peek_arguments(arguments)
    algo = peek.algo or ALGO_KEY
    if algo not in ALGOS:
        raise HyperparamsError(f"unknown algorithm {algo!r}: expected one of {sorted(ALGOS)}", file="--algo")
    for module in peek.gym_packages:
        importlib.import_module(module)
    overrides = _parse_store_dict("--hyperparams", peek.hyperparams)
    _parse_store_dict("--env-kwargs", peek.env_kwargs)
    _parse_store_dict("--eval-env-kwargs", peek.eval_env_kwargs)
    conf = peek.conf_file
    if conf is not None and not conf.endswith((".yml", ".yaml")):
        return  # a Python file or package is code the user runs on purpose
    if conf is None:  # the Zoo's own file for the algorithm
        import rl_zoo3

        conf = str(Path(rl_zoo3.__file__).parent / "hyperparams" / f"{algo}.yml")
    env_id = peek.env or "CartPole-v1"  # the Zoo's default
    ensure_env_registered(env_id)
    entries = load_hyperparams_file(conf)
    entry = _zoo_entry_name(entries, env_id, conf)
    hyperparams = dict(entries[entry])
    source = conf
    if peek.storage and peek.study_name and peek.trial_id:  # the Zoo loads the trial only for a non-zero id
        hyperparams.update(_study_params(peek.storage, peek.study_name, peek.trial_id, algo))
        source = f"{conf} with trial {peek.trial_id} of study {peek.study_name!r}"
    hyperparams.update(overrides)
    algo_class = DDPG if algo == ALGO_KEY else ALGOS[algo]
    parse_entry(hyperparams, env_id, algo=algo_class, file=source, entry=entry)


def unpickling_refusal(command: str, arguments: list[str]) -> str | None:
    """
    Why the Zoo's script would unpickle a model file here (another algorithm's, SB3's zips having no manifest),
    or None.
    """
    if {"-h", "--help"} & set(arguments):
        return None
    peek = peek_arguments(arguments)
    algo = peek.algo or ALGO_KEY
    if command == "enjoy":
        refusal = _log_folder_refusal(peek, arguments, algo)
        if refusal is not None:
            return refusal
    if command == "train" and peek.trained_agent:
        # The Zoo loads the pickles it finds beside the agent: its replay buffer and the normalisation statistics
        agent_dir = Path(peek.trained_agent).parent
        for pickled in (agent_dir / "replay_buffer.pkl", agent_dir / (peek.env or "CartPole-v1") / "vecnormalize.pkl"):
            if pickled.is_file():
                return (
                    f"--trained-agent unpickles {pickled}, which a file can use to run code; pass {UNSAFE_PICKLE} to "
                    "load it (only files you trust), or move it away"
                )
    if algo == ALGO_KEY:
        return None  # ZooDDPG.load reads the manifest, weights-only
    if command == "enjoy":
        what = f"enjoy loads a {algo} model by unpickling it"
    elif command == "train" and peek.trained_agent:
        what = f"--trained-agent loads a {algo} model by unpickling it"
    else:
        return None
    return (
        f"{what}, which a model file can use to run code; pass {UNSAFE_PICKLE} to load it anyway "
        f"(only files you trust), or use --algo {ALGO_KEY}, whose models load weights-only"
    )


class _ZooYamlLoader(yaml.SafeLoader):
    """YAML's safe loader, plus the one Python tag the Zoo writes in ``config.yml``: an ``OrderedDict``."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    assert isinstance(node, yaml.SequenceNode)
    pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
    return dict(pairs)


_ZooYamlLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def _log_folder_refusal(peek: argparse.Namespace, arguments: list[str], algo: str) -> str | None:
    """
    Why the Zoo's enjoy would run code from the run folder it reads, or None: it reads ``config.yml`` and
    ``args.yml`` with PyYAML's unsafe loader (any Python tag but the ``OrderedDict`` it writes itself is refused
    here) and unpickles ``vecnormalize.pkl``.
    """
    from rl_zoo3.utils import get_model_path

    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("-f", "--folder", default="rl-trained-agents")
    parser.add_argument("--exp-id", type=int, default=0)
    parser.add_argument("--load-best", action="store_true")
    parser.add_argument("--load-checkpoint", type=int)
    parser.add_argument("--load-last-checkpoint", action="store_true")
    more = parser.parse_known_args(arguments)[0]
    env_id = peek.env or "CartPole-v1"
    try:
        _, _, log_path = get_model_path(
            more.exp_id, more.folder, algo, env_id, more.load_best, more.load_checkpoint, more.load_last_checkpoint
        )
    except (AssertionError, ValueError):
        return None  # the Zoo's own error follows (no model there)
    stats_path = Path(log_path) / env_id
    for name in ("config.yml", "args.yml"):
        path = stats_path / name
        if not path.is_file():
            continue
        try:
            yaml.load(path.read_text(encoding="utf-8"), Loader=_ZooYamlLoader)
        except (yaml.YAMLError, UnicodeDecodeError) as error:
            return (
                f"{path} is not a YAML file as the Zoo writes them ({str(error).splitlines()[0]}); the Zoo reads it "
                f"with PyYAML's unsafe loader, which a file can use to run code; pass {UNSAFE_PICKLE} to allow it"
            )
    if (stats_path / "vecnormalize.pkl").is_file():
        return (
            f"enjoy unpickles {stats_path / 'vecnormalize.pkl'} (the normalisation statistics), which a file can use "
            f"to run code; pass {UNSAFE_PICKLE} to load it (only files you trust)"
        )
    return None
