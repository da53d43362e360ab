"""``sb3-ddpg-ext zoo SCRIPT [ARGS]``: ``python -m sb3_ddpg_ext.zoo SCRIPT [ARGS]``."""

import argparse
from typing import Any


def _zoo(args: argparse.Namespace) -> int:
    from sb3_ddpg_ext import zoo

    return zoo.main(args.zoo_args)


def add_parser(sub: Any) -> None:
    """:param sub: the ``sb3-ddpg-ext`` subparsers"""
    zoo = sub.add_parser(
        "zoo",
        add_help=False,
        help="run an RL Zoo script with ddpg_ext registered (python -m sb3_ddpg_ext.zoo)",
        description="sb3-ddpg-ext zoo {train,enjoy,plot_train,plot_from_file,all_plots} [Zoo arguments]",
    )
    zoo.add_argument("zoo_args", nargs=argparse.REMAINDER)
    zoo.set_defaults(func=_zoo)
