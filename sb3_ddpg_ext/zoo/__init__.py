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
"""

import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

from sb3_ddpg_ext.config import (
    DEFAULT_HYPERPARAMS,
    HyperparamsError,
)
from sb3_ddpg_ext.ddpg import DDPG
from sb3_ddpg_ext.noise import OUNoise, from_sb3_noise, make_action_noise
from sb3_ddpg_ext.persistence.manifest import ModelFileError
from sb3_ddpg_ext.schedules import parse_schedule
from sb3_ddpg_ext.zoo.checks import (
    ALGO_KEY,
    UNSAFE_PICKLE,
    check_enjoy_arguments,
    check_train_arguments,
    peek_arguments,
    unpickling_refusal,
)

__all__ = [
    "ALGO_KEY",
    "ZooDDPG",
    "convert_ddpg_ext_params",
    "main",
    "register",
    "sample_ddpg_ext_params",
]


_SCHEDULE_KEYS = ("actor_learning_rate", "critic_learning_rate", "noise_schedule")


def _zoo_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Read the keys of ours that the Zoo passes on as written: schedule strings, and its SB3 noise objects."""
    kwargs = dict(kwargs)
    if "noise_type" in kwargs and kwargs["noise_type"] is None:
        # A trial reloaded from a study without noise: the Zoo passes noise_type=None (and noise_std) on
        kwargs.pop("noise_type")
        kwargs.pop("noise_std", None)
    for key in _SCHEDULE_KEYS:
        if isinstance(kwargs.get(key), str):
            try:
                kwargs[key] = parse_schedule(kwargs[key])
            except ValueError as error:
                raise HyperparamsError(str(error), key=key) from None
    theta = kwargs.pop("noise_theta", None)  # ours: the Zoo does not know it and passes it on
    if "action_noise" in kwargs:
        # The Zoo builds SB3's noise from noise_type/noise_std: ours has the same parameters, and a scale the
        # schedule sets, and is seeded from the model's seed by the build path's rule
        # (sb3_ddpg_ext.common.seeding.Seeds)
        kwargs["action_noise"] = from_sb3_noise(kwargs["action_noise"])
    if theta is not None:
        noise = kwargs.get("action_noise")
        if not isinstance(noise, OUNoise):
            raise HyperparamsError(
                "is the Ornstein-Uhlenbeck noise's theta: give noise_type 'ornstein-uhlenbeck'", key="noise_theta"
            )
        kwargs["action_noise"] = OUNoise(noise.mean, noise.sigma, theta=theta, dt=noise.dt, n_envs=noise.n_envs)
    return kwargs


class ZooDDPG(DDPG):
    """
    :class:`sb3_ddpg_ext.DDPG` as the Zoo builds and loads it (registered as ``ddpg_ext``).

    Identical to ``DDPG`` (a model it saves is read by ``DDPG.load``), except that its constructor and ``load`` take
    what the Zoo passes on from a YAML file: schedule strings such as ``"lin_1e-3"`` for ``actor_learning_rate``,
    ``critic_learning_rate`` and ``noise_schedule``, and SB3's ``NormalActionNoise``/``OrnsteinUhlenbeckActionNoise``
    (built by the Zoo from ``noise_type``/``noise_std``), which become the package's ``GaussianNoise``/``OUNoise``
    with the same parameters, so that ``noise_schedule`` applies and the noise is seeded from the model's seed.
    """

    #: Let :meth:`load` unpickle (``--unsafe-pickle``); False: it loads weights-only
    unsafe_pickle: ClassVar[bool] = False

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **_zoo_kwargs(kwargs))

    @classmethod
    def load(  # type: ignore[override]
        cls,
        path: Any,
        env: Any = None,
        device: Any = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        weights_only: bool | None = None,
        **kwargs: Any,
    ) -> "ZooDDPG":
        """
        ``DDPG.load``, with the Zoo's keyword arguments read as the constructor reads them (schedule strings), and
        **weights-only by default**: the Zoo's ``enjoy`` and ``train --trained-agent`` rebuild the model from the
        file's manifest and never unpickle it (``DDPG.load(..., weights_only=True)``), unless ``python -m
        sb3_ddpg_ext.zoo ... --unsafe-pickle`` was given (it sets :attr:`unsafe_pickle`).

        ``noise_schedule`` and ``param_noise`` (the Zoo's ``--trained-agent`` passes the YAML's values) reach the
        exploration controller through ``DDPG.load`` itself, exactly as for a plain ``DDPG.load`` call.

        :param weights_only: None (default): weights-only unless :attr:`unsafe_pickle` is set
        """
        if weights_only is None:
            weights_only = not cls.unsafe_pickle
        model = super().load(
            path,
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            weights_only=weights_only,
            **_zoo_kwargs(kwargs),
        )
        return model  # type: ignore[return-value]


# ---------------------------------------------------------------------------------------------------------------------
# Hyperparameter search (the Zoo's -optimize)
# ---------------------------------------------------------------------------------------------------------------------


def convert_ddpg_ext_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn the parameters an Optuna trial sampled (``trial.params``) into ``ddpg_ext`` hyperparameters, in the form
    of a YAML entry (``noise_type``/``noise_std``, schedule strings), as the Zoo needs when it reloads a trial
    (``--storage ... --study-name ... --trial-id N``).

    The search space is the package's one (:mod:`sb3_ddpg_ext.tuning.space`, also ``sb3-ddpg-ext tune``'s): a
    stored parameter that is not one of its dimensions, or a value it cannot have (the study's database is input
    like any file), is refused before the Zoo sees it.

    :param sampled_params: the trial's parameters, as :func:`sample_ddpg_ext_params` names them
    :return: the hyperparameters (``noise_schedule: None`` for a constant schedule)
    :raises HyperparamsError: naming the parameter
    """
    from sb3_ddpg_ext.tuning.space import default_space

    her = any(name in sampled_params for name in ("n_sampled_goal", "goal_selection_strategy"))
    return default_space(her=her).to_overrides(sampled_params)


def sample_ddpg_ext_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    Optuna search space of ``ddpg_ext`` for the Zoo's ``-optimize``: the package's default space
    (:func:`sb3_ddpg_ext.tuning.space.default_space`, the one ``sb3-ddpg-ext tune`` searches), with HER's goal
    strategy when the entry uses HER.

    :param trial: the Optuna trial
    :param n_actions: the action dimension (for the noise)
    :param n_envs: number of envs
    :param additional_args: the Zoo's extras (``using_her_replay_buffer``, ``her_kwargs``)
    :return: constructor arguments for :class:`ZooDDPG` (noise as an object, as the Zoo's samplers return it)
    """
    from sb3_ddpg_ext.tuning.space import default_space

    space = default_space(her=bool(additional_args.get("using_her_replay_buffer")))
    space.suggest(trial)
    hyperparams = space.to_overrides(trial.params)
    if "replay_buffer_kwargs" in hyperparams:
        hyperparams["replay_buffer_kwargs"] = {
            **additional_args.get("her_kwargs", {}),
            **hyperparams["replay_buffer_kwargs"],
        }
    noise_type = hyperparams.pop("noise_type")
    noise_std = hyperparams.pop("noise_std")
    hyperparams["action_noise"] = make_action_noise(noise_type, noise_std, n_actions)
    return hyperparams


# ---------------------------------------------------------------------------------------------------------------------
# Registration and hand-over
# ---------------------------------------------------------------------------------------------------------------------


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


if __name__ == "__main__":
    sys.exit(main())
