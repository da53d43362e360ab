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

__all__ = ["ALGO_KEY", "UNSAFE_PICKLE", "check_enjoy_arguments", "check_run_folder_config", "check_train_arguments"]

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
    config = parse_entry(hyperparams, env_id, algo=algo_class, file=source, entry=entry)
    if config.noise_type in ("colored", "pink"):  # the Zoo would stop on it with "Unknown noise type"
        raise HyperparamsError(
            f"the RL Zoo builds the action noise itself, of types 'normal' and 'ornstein-uhlenbeck' only: train "
            f"{config.noise_type} noise with sb3-ddpg-ext train (or tune, compare)",
            file=source,
            entry=entry,
            key="noise_type",
        )


def check_enjoy_arguments(arguments: list[str]) -> None:
    """
    Check the enjoy values the Zoo would ``eval``: ``--env-kwargs`` (the run folder's files are checked by
    :func:`unpickling_refusal`, which ``--unsafe-pickle`` skips); and register the env, as for train: the Zoo's enjoy
    looks ``--env`` up in Gymnasium's registry before it imports anything, so the Fetch tasks (gymnasium-robotics,
    :data:`sb3_ddpg_ext.config.envs.ENV_PACKAGES`) would be unknown to it without ``--gym-packages``.

    :param arguments: the enjoy script's arguments
    :raises HyperparamsError: naming the option and the key, or an env no installed package registers
    """
    peek = peek_arguments(arguments)
    _parse_store_dict("--env-kwargs", peek.env_kwargs)
    for module in peek.gym_packages:
        importlib.import_module(module)
    if peek.env is not None:
        ensure_env_registered(peek.env)


def unpickling_refusal(command: str, arguments: list[str]) -> str | None:
    """
    Why the Zoo's script would unpickle a model file here (another algorithm's, SB3's zips having no manifest),
    or None.
    """
    if {"-h", "--help"} & set(arguments):
        return None
    if command == "plot_from_file":
        # Its --input (and --merge files) are the pickles all_plots writes: unpickling runs what a file holds
        return (
            f"plot_from_file unpickles its --input and --merge files, which a file can use to run code; pass "
            f"{UNSAFE_PICKLE} to read them (only files you wrote, with all_plots -o)"
        )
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


def _plain_data(value: Any) -> bool:
    """Whether a value is made of numbers, strings, booleans, None, lists, tuples and dicts only."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return True
    if isinstance(value, (list, tuple)):
        return all(_plain_data(item) for item in value)
    if isinstance(value, dict):
        return all(isinstance(key, str) and _plain_data(item) for key, item in value.items())
    return False


def check_run_folder_config(config: dict[str, Any], args: dict[str, Any] | None, file: str) -> None:
    """
    Check, with the safe reader, every value of a run folder's ``config.yml`` and ``args.yml`` that the Zoo's enjoy
    ``eval``-s, imports, calls or passes on: ``normalize`` (a string it ``eval``-s: a mapping of ``VecNormalize``'s
    arguments, plain literals only), ``env_wrapper`` and ``vec_env_wrapper`` (classes it imports and calls: under
    :data:`sb3_ddpg_ext.config.ALLOWED_MODULES` and wrapper classes), ``env_kwargs`` of both files (passed to the
    env's constructor: a mapping of plain values), ``frame_stack`` and ``replay_buffer_class``.

    :param config: ``config.yml`` as read (YAML's safe loader)
    :param args: ``args.yml`` as read, or None where there is none
    :param file: the ``config.yml`` path, named in errors
    :raises HyperparamsError: naming the file and the key
    """
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    from sb3_ddpg_ext.config.fields import Where, check_keywords, class_list, literal_mapping

    where = Where(file, None)
    if not isinstance(config, dict):
        raise where.error(None, f"expected a mapping of hyperparameters, got {type(config).__name__}")
    normalize = config.get("normalize", False)
    if not isinstance(normalize, bool):
        mapping = literal_mapping(where, "normalize", normalize)
        if not _plain_data(mapping):  # the Zoo eval()s the string: literals only, nothing it would look up
            raise where.error("normalize", f"expected VecNormalize's arguments as plain values, got {normalize!r}")
        check_keywords(where, "normalize", mapping, VecNormalize, exclude=("venv",))
    class_list(where, "env_wrapper", config.get("env_wrapper"), gym.Wrapper, "a gymnasium wrapper class")
    class_list(where, "vec_env_wrapper", config.get("vec_env_wrapper"), VecEnvWrapper, "a VecEnvWrapper class")
    frame_stack = config.get("frame_stack", 0)
    if isinstance(frame_stack, bool) or not isinstance(frame_stack, int) or frame_stack < 0:
        raise where.error("frame_stack", f"expected a number of frames (an integer >= 0), got {frame_stack!r}")
    if not isinstance(config.get("replay_buffer_class", ""), str):
        raise where.error("replay_buffer_class", f"expected a string, got {config['replay_buffer_class']!r}")
    sources = [(where, config.get("env_kwargs"))]
    if args is not None:
        args_file = str(Path(file).with_name("args.yml"))
        if not isinstance(args, dict) or "env_kwargs" not in args:
            raise HyperparamsError("expected the Zoo's saved arguments, with env_kwargs", file=args_file)
        sources.append((Where(args_file, None), args["env_kwargs"]))
    for source, env_kwargs in sources:
        if env_kwargs is not None and not (isinstance(env_kwargs, dict) and _plain_data(env_kwargs)):
            raise source.error("env_kwargs", f"expected a mapping of plain values, got {env_kwargs!r}")


def _log_folder_refusal(peek: argparse.Namespace, arguments: list[str], algo: str) -> str | None:
    """
    Why the Zoo's enjoy would run code from the run folder it reads, or None: it reads ``config.yml`` and
    ``args.yml`` with PyYAML's unsafe loader (any Python tag but the ``OrderedDict`` it writes itself is refused
    here), ``eval``-s, imports and calls some of their values (:func:`check_run_folder_config`), and unpickles
    ``vecnormalize.pkl``.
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
    trust = f"pass {UNSAFE_PICKLE} to trust the run folder (only folders you trust)"
    read: dict[str, Any] = {}
    for name in ("config.yml", "args.yml"):
        path = stats_path / name
        if not path.is_file():
            continue
        try:
            read[name] = yaml.load(path.read_text(encoding="utf-8"), Loader=_ZooYamlLoader)
        except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as error:
            return (
                f"{path} is not a YAML file as the Zoo writes them ({str(error).splitlines()[0]}); the Zoo reads it "
                f"with PyYAML's unsafe loader, which a file can use to run code; {trust}"
            )
    if read:
        try:
            check_run_folder_config(read.get("config.yml", {}), read.get("args.yml"), str(stats_path / "config.yml"))
        except HyperparamsError as error:
            return f"{' '.join(str(error).split())}: the Zoo would eval, import or call it; {trust}"
    if (stats_path / "vecnormalize.pkl").is_file():
        return (
            f"enjoy unpickles {stats_path / 'vecnormalize.pkl'} (the normalisation statistics), which a file can use "
            f"to run code; pass {UNSAFE_PICKLE} to load it (only files you trust)"
        )
    return None
