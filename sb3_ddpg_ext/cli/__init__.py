"""
The ``sb3-ddpg-ext`` command: argument parsing only, every command a function of the package.

=====================  ==============================================================================
``train``              :func:`sb3_ddpg_ext.run.training.train_and_save` from an entry (``cli/train.py``)
``zoo``                the RL Zoo's scripts with ``ddpg_ext`` registered (``python -m sb3_ddpg_ext.zoo``)
=====================  ==============================================================================

Each command's module has ``add_parser(subparsers)``, which adds its parser and sets ``func``. A bad argument or
hyperparameter ends the command with exit status 2 and one line on stderr, never a traceback.
"""

import argparse
import importlib
import sys

from sb3_ddpg_ext.config import HyperparamsError
from sb3_ddpg_ext.distributed import StorageError
from sb3_ddpg_ext.run.folder import next_run_dir

__all__ = ["COMMANDS", "build_parser", "main", "next_run_dir"]

#: The commands' modules (``sb3_ddpg_ext.cli.<name>``), in the order ``--help`` lists them.
COMMANDS = ("train", "tune", "zoo", "compare")


def build_parser() -> argparse.ArgumentParser:
    """:return: the parser of the ``sb3-ddpg-ext`` command"""
    parser = argparse.ArgumentParser(
        prog="sb3-ddpg-ext", description="DDPG for Stable-Baselines3: train, tune, compare, Zoo."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"sb3_ddpg_ext.cli.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """
    :param argv: the arguments (default: ``sys.argv[1:]``)
    :return: the exit status (2 for a bad argument, hyperparameter file or value, with one line on stderr)
    """
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (HyperparamsError, StorageError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
