"""
Registration and hand-over: :func:`register` adds ``ddpg_ext`` to the Zoo's three tables, :func:`main` (``python -m
sb3_ddpg_ext.zoo``) registers, checks the command line and hands over to the Zoo's own script.
"""

import importlib
import sys
from collections.abc import Callable
from pathlib import Path

from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS, HyperparamsError
from sb3_ddpg_ext.persistence.manifest import ModelFileError
from sb3_ddpg_ext.zoo.algorithm import ZooDDPG
from sb3_ddpg_ext.zoo.checks import (
    ALGO_KEY,
    UNSAFE_PICKLE,
    check_enjoy_arguments,
    check_train_arguments,
    peek_arguments,
    unpickling_refusal,
)
from sb3_ddpg_ext.zoo.sampler import convert_ddpg_ext_params, sample_ddpg_ext_params

__all__ = ["ZOO_SCRIPTS", "main", "register", "zoo_arguments"]


def register() -> None:
    """
    Add ``ddpg_ext`` to rl_zoo3's algorithm, sampler and converter tables (idempotent).

    The Zoo reads these tables when its scripts run, so call this before ``rl_zoo3.train.train()`` and friends.
    Importing rl_zoo3 needs the ``zoo`` extra (``pip install sb3-ddpg-ext[zoo]``).
    """
    try:
        from rl_zoo3 import hyperparams_opt, utils
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError("the RL Zoo integration needs rl_zoo3: pip install 'sb3-ddpg-ext[zoo]'") from error
    utils.ALGOS[ALGO_KEY] = ZooDDPG
    hyperparams_opt.HYPERPARAMS_SAMPLER[ALGO_KEY] = sample_ddpg_ext_params
    hyperparams_opt.HYPERPARAMS_CONVERTER[ALGO_KEY] = convert_ddpg_ext_params


#: The Zoo's scripts, as ``rl_zoo3.cli`` names them: (module, function). Imported when run (the plots need the
#: Zoo's ``plots`` extra, seaborn).
ZOO_SCRIPTS = {
    "train": ("rl_zoo3.train", "train"),
    "enjoy": ("rl_zoo3.enjoy", "enjoy"),
    "plot_train": ("rl_zoo3.plots.plot_train", "plot_train"),
    "plot_from_file": ("rl_zoo3.plots.plot_from_file", "plot_from_file"),
    "all_plots": ("rl_zoo3.plots.all_plots", "all_plots"),
}


def _script(command: str) -> Callable[[], None]:
    module_name, function = ZOO_SCRIPTS[command]
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        extra = " (the Zoo's plots need: pip install 'rl_zoo3[plots]')" if "plots" in module_name else ""
        raise ImportError(f"cannot run the Zoo's {command}: {error}{extra}") from error
    return getattr(module, function)


_USAGE = f"""usage: python -m sb3_ddpg_ext.zoo {{train,enjoy,plot_train,plot_from_file,all_plots}} [Zoo arguments]

Registers the '{ALGO_KEY}' algorithm in the RL Baselines3 Zoo, then runs the Zoo's own script with the arguments
given (see each script's --help). With --algo {ALGO_KEY} (the default here), train reads
{DEFAULT_HYPERPARAMS} unless --conf-file names another file, and checks the file's entry and the --hyperparams
values with the package's safe reader first.

enjoy and train --trained-agent load {ALGO_KEY} models weights-only (from the file's manifest, never unpickling
it); {UNSAFE_PICKLE} lets them unpickle, which a model file can use to run code: only for files you trust. Other
algorithms' (SB3's) model files can only be unpickled, so they need {UNSAFE_PICKLE}. enjoy checks the run folder's
config.yml and args.yml with the safe reader first (the Zoo evals, imports and calls some of their values: normalize,
env_wrapper, vec_env_wrapper), and refuses vecnormalize.pkl; plot_from_file unpickles its input: both need
{UNSAFE_PICKLE} to trust the files.
"""


def zoo_arguments(command: str, arguments: list[str]) -> list[str]:
    """
    The arguments handed to the Zoo's script: ``--num-threads 1``, ``--algo ddpg_ext`` and our ``--conf-file``
    put first, so that the user's own, later on the command line, win.

    :param command: the Zoo script (``train``, ``enjoy``...)
    :param arguments: the user's arguments
    :return: the arguments for the Zoo
    """
    peek = peek_arguments(arguments)
    prefix: list[str] = []
    if command in ("train", "enjoy"):
        # One PyTorch thread: the fastest for the small networks of these tasks on CPU, by far on a busy machine
        prefix += ["--num-threads", "1"]
        if peek.algo is None:
            prefix += ["--algo", ALGO_KEY]
    if command == "train" and (peek.algo or ALGO_KEY) == ALGO_KEY and peek.conf_file is None:
        prefix += ["--conf-file", str(DEFAULT_HYPERPARAMS)]
    return prefix + list(arguments)


def main(argv: list[str] | None = None) -> int:
    """
    ``python -m sb3_ddpg_ext.zoo SCRIPT [ARGS]``: register ``ddpg_ext``, then run the Zoo's ``SCRIPT`` with ``ARGS``.

    :param argv: the arguments (default: ``sys.argv[1:]``)
    :return: the exit status
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_USAGE)
        return 0 if argv else 2
    command, arguments = argv[0], [arg for arg in argv[1:] if arg != UNSAFE_PICKLE]
    unsafe_pickle = len(arguments) < len(argv) - 1
    if command not in ZOO_SCRIPTS:
        print(f"error: unknown script {command!r}; expected one of {list(ZOO_SCRIPTS)}\n\n{_USAGE}", file=sys.stderr)
        return 2
    register()
    script = _script(command)
    arguments = zoo_arguments(command, arguments)
    if command in ("train", "enjoy") and not {"-h", "--help"} & set(arguments):
        try:
            (check_train_arguments if command == "train" else check_enjoy_arguments)(arguments)
        except HyperparamsError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    refusal = None if unsafe_pickle else unpickling_refusal(command, arguments)
    if refusal is not None:
        print(f"error: {refusal}", file=sys.stderr)
        return 2
    saved_argv = sys.argv
    sys.argv = [f"{Path(sys.argv[0]).name} {command}", *arguments]
    ZooDDPG.unsafe_pickle = unsafe_pickle
    try:
        script()
    except SystemExit as exit_:  # argparse's --help and errors
        return int(exit_.code or 0) if not isinstance(exit_.code, str) else 1
    except ModelFileError as error:  # weights-only loading refused the file
        message = " ".join(str(error).split())
        hint = f" (here: {UNSAFE_PICKLE})" if "weights_only=False" in message else ""
        print(f"error: {message}{hint}", file=sys.stderr)
        return 2
    finally:
        sys.argv = saved_argv
        ZooDDPG.unsafe_pickle = False
    return 0
