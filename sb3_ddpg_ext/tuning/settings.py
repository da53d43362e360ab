"""
What a search is (:class:`TuneSettings`, passed to every worker), the checks made before it starts, and the rule of
which trials count towards ``--n-trials``.

**Which trials count.** ``--n-trials`` is the total for the study, over every run of the command and every worker on
every machine. A trial counts when it has a result: COMPLETE, PRUNED, or FAILED because it diverged (a measured
outcome of its parameters, marked ``diverged`` in its user attributes; not counting it would let a space where
everything diverges search for ever). A trial FAILED because its worker died (its heartbeat stopped) does not count:
its parameters are queued again and the retry counts when it finishes. Nor does a trial refused before it ran.
"""

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sb3_ddpg_ext.config import HyperparamsError, ZooConfig

__all__ = [
    "AGGREGATES",
    "FINAL_SEED_BASE",
    "MAX_SEEDS",
    "TuneSettings",
    "TuningError",
    "aggregate",
    "counts",
    "learning_starts_of",
]

#: The study's user attribute holding the settings a resumed search must share.
SETTINGS_ATTR = "sb3_ddpg_ext_tune"
#: Seeds per trial by default: three runs, so that one lucky seed cannot carry a trial (a search's cost is three
#: times one seed's; ``--seeds-per-trial 1`` keeps the single-seed search)
DEFAULT_SEEDS_PER_TRIAL = 3
#: Held-out seeds of the final check by default (``FINAL_SEED_BASE + i``)
DEFAULT_FINAL_SEEDS = 5
#: The final check's first seed: far above any search's seeds (``seed .. seed + seeds_per_trial - 1``)
FINAL_SEED_BASE = 1000
#: The most seeds of a trial (``--seeds-per-trial``) and of the final check (``--final-seeds``): each seed is a full
#: training run, so a thousand is already a long search; more is a typing mistake, refused before anything is
#: allocated (10^12 took 2 GB in seconds)
MAX_SEEDS = 1000
AGGREGATES = ("mean", "iqm")


class TuningError(HyperparamsError):
    """A search that cannot run as asked (budget, study, sampler, refused trial): reported in one line, exit 2."""


@dataclass(frozen=True)
class TuneSettings:
    """
    A search, as plain values (sent to worker processes).

    :param env_id: the Gymnasium id
    :param n_trials: trials for the study in total (see the module's documentation for which count)
    :param n_timesteps: training steps of each trial
    :param hyperparams: the Zoo-format file whose env entry every trial starts from (None: the package's)
    :param space: the search space file (None: the default space)
    :param storage: the storage URL (None: ``study.db`` in ``output_dir``)
    :param study_name: the study's name
    :param output_dir: where the embedded storage, the best entry, the CSV and the plots go
    :param n_jobs: worker processes on this machine
    :param num_threads: PyTorch threads of each (None: one, see :func:`sb3_ddpg_ext.distributed.plan_workers`; -1:
        PyTorch's default)
    :param sampler: ``"tpe"``, ``"random"`` or ``"cmaes"``
    :param pruner: ``"median"``, ``"halving"``, ``"hyperband"``, ``"none"``, or an Optuna pruner (picklable)
    :param eval_freq: evaluate every this many steps (None: a fifth of the budget)
    :param n_eval_episodes: episodes of each evaluation
    :param seed: the seed of every trial's run (:class:`sb3_ddpg_ext.common.seeding.Seeds`), and of the samplers
    :param device: PyTorch device of the trials
    :param heartbeat_interval: seconds between heartbeats of a running trial
    :param grace_period: seconds without a heartbeat after which a trial counts as dead
    :param max_retry: how many times a dead trial's parameters are queued again
    :param seeds_per_trial: seeds each trial trains on (``seed``, ``seed + 1``, ...), each its own run, one after the
        other in the trial's worker; the trial's value aggregates their final returns (at most :data:`MAX_SEEDS`)
    :param trial_aggregate: ``"mean"`` or ``"iqm"`` (interquartile mean) of the seeds' final returns
    :param final_seeds: seeds the best entry is retrained on before it is written as tuned
        (:data:`FINAL_SEED_BASE` ``+ i``, seeds the search never used; at most :data:`MAX_SEEDS`); 0: no check, the
        entry is written as searched
    :param final_candidates: how many of the best trials take the final check; the entry written is the one with
        the best held-out result (:func:`sb3_ddpg_ext.tuning.final_check.choose`); 1: the best trial only
    :param fit_space: fit the default space's budget-bound dimensions to ``n_timesteps`` (see
        :func:`sb3_ddpg_ext.tuning.space.fit_to_budget`); a space file's dimensions are never changed
    """

    env_id: str
    n_trials: int
    n_timesteps: int
    hyperparams: str | None = None
    space: str | None = None
    storage: str | None = None
    study_name: str | None = None
    output_dir: str = "logs/tune"
    n_jobs: int = 1
    num_threads: int | None = None
    sampler: str = "tpe"
    pruner: Any = "median"
    eval_freq: int | None = None
    n_eval_episodes: int = 5
    seed: int = 0
    device: str = "auto"
    heartbeat_interval: int = 10
    grace_period: int = 30
    max_retry: int | None = 2
    seeds_per_trial: int = DEFAULT_SEEDS_PER_TRIAL
    trial_aggregate: str = "mean"
    final_seeds: int = DEFAULT_FINAL_SEEDS
    final_candidates: int = 1
    fit_space: bool = True

    @property
    def name(self) -> str:
        """The study's name (default: ``ddpg_ext-<env_id>``)."""
        return self.study_name or f"ddpg_ext-{self.env_id}"

    @property
    def evaluation_freq(self) -> int:
        """Steps between evaluations."""
        return self.eval_freq if self.eval_freq is not None else max(1, self.n_timesteps // 5)

    @property
    def trial_seeds(self) -> list[int]:
        """The seeds of every trial: ``seed .. seed + seeds_per_trial - 1``."""
        return [self.seed + i for i in range(self.seeds_per_trial)]

    @property
    def held_out_seeds(self) -> list[int]:
        """The seeds of the final check, which the search never used."""
        return [FINAL_SEED_BASE + i for i in range(self.final_seeds)]

    def resolve(self, log: "Callable[[str], None] | None" = None) -> "tuple[ZooConfig, Any]":
        """
        :return: the entry trials start from (with ``n_timesteps``) and the search space, both checked
        :raises HyperparamsError: for a bad entry, space or budget
        """
        from sb3_ddpg_ext.distributed.workers import plan_workers
        from sb3_ddpg_ext.run.build import probe_env, resolve_config
        from sb3_ddpg_ext.run.goals import check_goal_task
        from sb3_ddpg_ext.tuning.space_file import load_space

        if self.study_name is not None:
            from sb3_ddpg_ext.distributed import StorageError, check_study_name

            try:
                check_study_name(self.study_name)
            except StorageError as error:
                raise TuningError(str(error), file="command line") from None
        try:  # booleans, too many workers for the cores, more threads than cores
            plan_workers(self.n_jobs, self.num_threads)
        except (TypeError, ValueError) as error:
            raise TuningError(str(error)) from None
        if self.n_trials < 1 or self.n_timesteps < 1 or self.n_eval_episodes < 1 or self.n_jobs < 1:
            raise TuningError("n_trials, n_timesteps, n_eval_episodes and n_jobs must be at least 1")
        from sb3_ddpg_ext.common.validation import check_int

        try:
            check_int("seeds_per_trial", self.seeds_per_trial, minimum=1, maximum=MAX_SEEDS)
            check_int("final_seeds", self.final_seeds, minimum=0, maximum=MAX_SEEDS)
            check_int("final_candidates", self.final_candidates, minimum=1)
        except (TypeError, ValueError) as error:
            raise TuningError(str(error)) from None
        if self.final_candidates > 1 and self.final_seeds == 0:
            raise TuningError(
                f"--final-candidates {self.final_candidates} chooses among trials by their final check, and "
                "--final-seeds 0 runs none: give --final-seeds N",
                file="command line",
            )
        if self.trial_aggregate not in AGGREGATES:
            raise TuningError(f"unknown trial aggregate {self.trial_aggregate!r}: expected one of {AGGREGATES}")
        if self.seed + self.seeds_per_trial > FINAL_SEED_BASE and self.final_seeds > 0:
            raise TuningError(
                f"the search's seeds {self.seed}..{self.seed + self.seeds_per_trial - 1} reach the final check's "
                f"held-out seeds (from {FINAL_SEED_BASE}): use a lower --seed",
                file="command line",
            )
        if not 0 < self.heartbeat_interval < self.grace_period:
            raise TuningError(
                f"the grace period ({self.grace_period} s) must be longer than the heartbeat interval "
                f"({self.heartbeat_interval} s), or live trials would count as dead",
                file="command line",
            )
        config = resolve_config(self.env_id, self.hyperparams, overrides={"n_timesteps": self.n_timesteps})
        probe_env(config)  # env_kwargs the env takes but cannot run with: refused before any trial
        check_goal_task(config)  # HER on a goal env only, a goal env reporting is_success
        space = load_space(self.space, config)
        if self.space is None and self.fit_space:
            from sb3_ddpg_ext.tuning.space import fit_to_budget

            space, notes = fit_to_budget(space, self.n_timesteps, self.evaluation_freq)
            if log is not None:
                for note in notes:
                    log(note)
        check_budget(self, config, space)
        return config, space

    def command(self) -> str:
        """:return: the ``sb3-ddpg-ext tune`` command of this search (its options that are not the defaults)"""
        import shlex

        parts = ["sb3-ddpg-ext", "tune", "--env", self.env_id, "--n-trials", str(self.n_trials)]
        parts += ["--n-timesteps", str(self.n_timesteps)]
        options = [
            ("--hyperparams", self.hyperparams, None),
            ("--space", self.space, None),
            ("--storage", None if self.storage is None else "URL", None),
            ("--study-name", self.study_name, None),
            ("--sampler", self.sampler, "tpe"),
            ("--pruner", self.pruner if isinstance(self.pruner, str) else "CUSTOM", "median"),
            ("--eval-freq", self.eval_freq, None),
            ("--n-eval-episodes", self.n_eval_episodes, 5),
            ("--seed", self.seed, 0),
            ("--seeds-per-trial", self.seeds_per_trial, DEFAULT_SEEDS_PER_TRIAL),
            ("--trial-aggregate", self.trial_aggregate, "mean"),
            ("--final-seeds", self.final_seeds, DEFAULT_FINAL_SEEDS),
            ("--final-candidates", self.final_candidates, 1),
        ]
        for flag, value, default in options:
            if value is not None and value != default:
                parts += [flag, str(value)]
        if not self.fit_space:
            parts.append("--no-fit-space")
        return shlex.join(parts)

    def record(self, config: ZooConfig, space: Any) -> dict[str, Any]:
        """:return: what a study stores of this search, and a resumed one must share"""
        from sb3_ddpg_ext.common.files import to_yaml_safe

        record = {
            "env_id": self.env_id,
            "n_timesteps": self.n_timesteps,
            "eval_freq": self.evaluation_freq,
            "n_eval_episodes": self.n_eval_episodes,
            "seed": self.seed,
            "entry": to_yaml_safe(config.hyperparams),
            "space": space.describe(),
        }
        if self.seeds_per_trial > 1:  # a single-seed search records what it always did (its studies resume)
            record.update(seeds_per_trial=self.seeds_per_trial, trial_aggregate=self.trial_aggregate)
        return record


def learning_starts_of(config: ZooConfig) -> int:
    """:return: the entry's ``learning_starts`` (or the algorithm's default)"""
    import inspect

    if "learning_starts" in config.model_kwargs:
        return int(config.model_kwargs["learning_starts"])
    default = inspect.signature(config.algo_class.__init__).parameters.get("learning_starts")
    return int(default.default) if default is not None and isinstance(default.default, int) else 100


def check_budget(settings: TuneSettings, config: ZooConfig, space: Any) -> None:
    """
    Refuse a budget that cannot reach one evaluation after learning starts (evaluations run every ``eval_freq``
    steps once learning has started, and at the end).

    :raises TuningError: naming the values and what to change
    """
    n = settings.n_timesteps
    if settings.evaluation_freq > n:
        raise TuningError(
            f"--eval-freq {settings.evaluation_freq} is more than --n-timesteps {n}: a trial would end before its "
            "first evaluation; lower --eval-freq",
            file="command line",
        )
    largest = space.largest("learning_starts")
    starts = int(largest) if largest is not None else learning_starts_of(config)
    if n <= starts:
        source = "the search space allows" if largest is not None else "the entry has"
        raise TuningError(
            f"--n-timesteps {n} does not reach past learning_starts {starts} ({source} it): a trial would end "
            "before it trains, with nothing to evaluate; raise --n-timesteps or narrow learning_starts in the space "
            "(--space FILE with 'learning_starts: {choices: [...]}')",
            file="command line",
        )


def counts(trial: Any) -> bool:
    """:return: whether a (frozen) trial counts towards ``--n-trials`` (see the module's documentation)"""
    from optuna.trial import TrialState

    if trial.state in (TrialState.COMPLETE, TrialState.PRUNED):
        return True
    return trial.state == TrialState.FAIL and trial.user_attrs.get("diverged") is True


def worker_label(worker: int) -> str:
    """:return: ``host:pid:worker``, recorded with each trial"""
    import socket

    return f"{socket.gethostname()}:{os.getpid()}:{worker}"


def aggregate(values: "list[float]", how: str) -> float:
    """
    :param values: the seeds' final returns
    :param how: ``"mean"`` or ``"iqm"`` (the mean of the middle 50%, ``rliable.metrics.aggregate_iqm``: below 4
        values it trims nothing and equals the mean)
    :return: the aggregate
    """
    import numpy as np

    if how == "mean":
        return float(np.mean(values))
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(values, dtype=float)))
