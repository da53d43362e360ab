"""
RL Baselines3 Zoo integration: ``ddpg_ext`` as an algorithm of ``rl_zoo3``, without forking the Zoo.

The Zoo has no plugin mechanism; it looks algorithms up in three module-level tables (``rl_zoo3.utils.ALGOS``,
``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER``). :func:`register` adds
``ddpg_ext`` to them, and this module, run instead of the Zoo's, registers and then hands over to the Zoo's own
scripts unchanged::

    python -m sb3_ddpg_ext.zoo train --algo ddpg_ext --env Pendulum-v1
    python -m sb3_ddpg_ext.zoo train --algo ddpg_ext --env Pendulum-v1 -optimize --n-trials 20 -n 20000
    python -m sb3_ddpg_ext.zoo enjoy --algo ddpg_ext --env Pendulum-v1 -f logs/
    python -m sb3_ddpg_ext.zoo plot_train --algo ddpg_ext --env Pendulum-v1 -f logs/

For ``--algo ddpg_ext`` (the default here) the module passes ``--conf-file`` with the package's
``hyperparams/ddpg_ext.yml``, unless the command names another file. Before handing over, it reads that file's
entry and the ``--hyperparams``/``--env-kwargs`` values with :mod:`sb3_ddpg_ext.config`, the package's safe reader:
the Zoo ``eval``-s some strings of these, so a file or value the safe reader rejects stops here with an error that
names the file, the entry and the key, before the Zoo runs anything.

What the Zoo hands to the algorithm class goes through :class:`ZooDDPG`, which reads our keys the Zoo does not know
(schedule strings for ``actor_learning_rate``, ``critic_learning_rate`` and ``noise_schedule``) and swaps the SB3
noise objects the Zoo builds from ``noise_type``/``noise_std`` for the package's (seeded, per-env, schedulable).

* :mod:`~sb3_ddpg_ext.zoo.algorithm`: :class:`ZooDDPG`;
* :mod:`~sb3_ddpg_ext.zoo.sampler`: the sampler and converter of the Zoo's ``-optimize``;
* :mod:`~sb3_ddpg_ext.zoo.handover`: :func:`register` and :func:`main`, the hand-over to the Zoo's scripts;
* :mod:`~sb3_ddpg_ext.zoo.checks`: what is checked before the Zoo evals or unpickles anything.
"""

from sb3_ddpg_ext.zoo.algorithm import ZooDDPG
from sb3_ddpg_ext.zoo.checks import ALGO_KEY, UNSAFE_PICKLE, check_enjoy_arguments, check_train_arguments
from sb3_ddpg_ext.zoo.handover import ZOO_SCRIPTS, main, register, zoo_arguments
from sb3_ddpg_ext.zoo.sampler import convert_ddpg_ext_params, sample_ddpg_ext_params

__all__ = [
    "ALGO_KEY",
    "UNSAFE_PICKLE",
    "ZOO_SCRIPTS",
    "ZooDDPG",
    "check_enjoy_arguments",
    "check_train_arguments",
    "convert_ddpg_ext_params",
    "main",
    "register",
    "sample_ddpg_ext_params",
    "zoo_arguments",
]
