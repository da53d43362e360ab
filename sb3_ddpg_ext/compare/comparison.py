"""
A comparison from start to end: :func:`build_grid` resolves and checks every cell (nothing runs),
:func:`run_comparison` enqueues the missing ones on the grid's storage, runs them with workers here and writes the
report. ``sb3-ddpg-ext compare`` is these two behind an argument parser (:mod:`sb3_ddpg_ext.cli.compare`).
"""

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.common.validation import check_seed, is_integer
from sb3_ddpg_ext.compare.cell import CellSpec, algo_key
from sb3_ddpg_ext.compare.grid import (
    DEFAULT_STUDY,
    POLL_INTERVAL,
    GridError,
    cell_state,
    cell_trials,
    open_study,
    open_study_readonly,
    plan_grid,
    worker_main,
)
from sb3_ddpg_ext.compare.methods import is_method, list_methods, load_variants, resolve_method, zoo_entry_note
from sb3_ddpg_ext.compare.report import write_report
from sb3_ddpg_ext.compare.verdicts import DEFAULT_LAST_K
from sb3_ddpg_ext.stats import DEFAULT_REPS

__all__ = ["CompareResult", "build_grid", "run_comparison"]


def _per_env(name: str, values: Sequence[int], envs: Sequence[str]) -> list[int]:
    if len(values) == 1:
        return list(values) * len(envs)
    if len(values) != len(envs):
        raise GridError(f"{name}: give one value, or one per env ({len(envs)}), got {len(values)}")
    return list(values)


def build_grid(
    envs: Sequence[str],
    methods: Sequence[str],
    seeds: "int | Sequence[int]",
    n_timesteps: "int | Sequence[int]",
    eval_freq: "int | Sequence[int]",
    n_eval_episodes: int = 10,
    hyperparams: "str | os.PathLike[str] | None" = None,
    overrides: Mapping[str, Any] | None = None,
    variants: "str | os.PathLike[str] | None" = None,
) -> list[CellSpec]:
    """
    The grid's cells, every entry resolved and checked (nothing runs).

    :param envs: the envs
    :param methods: the methods (:func:`list_methods`)
    :param seeds: a number of seeds (``0 .. n-1``) or the seeds
    :param n_timesteps: the budget, one for all envs or one per env
    :param eval_freq: evaluate every this many steps, one for all envs or one per env
    :param n_eval_episodes: episodes per evaluation
    :param hyperparams: our hyperparameter file (``ddpg-ext`` and the presets' env setup)
    :param overrides: keys replacing every method's entry's (file form)
    :param variants: the variants file of ``METHOD@VARIANT`` methods
        (:func:`~sb3_ddpg_ext.compare.methods.load_variants`)
    :return: the cells, seed by seed (in the order of ``seeds``), then by env and method
    :raises GridError: for a bad grid (unknown method, eval_freq above the budget...)
    :raises HyperparamsError: for an unknown env or a refused entry
    """
    unknown = [m for m in methods if not is_method(m)]
    if unknown:
        raise GridError(
            f"unknown method(s) {', '.join(unknown)}: expected some of {', '.join(list_methods())} "
            "(or METHOD@VARIANT with --variants)"
        )
    variant_entries = load_variants(variants) if variants is not None else None
    if not envs or not methods:
        raise GridError("give at least one env and one method")
    for name, values in (("--env", list(envs)), ("--presets", list(methods))):
        repeated = sorted({value for value in values if values.count(value) > 1})
        if repeated:
            raise GridError(f"{name} repeats {', '.join(repeated)}: give each once")
    seed_list = list(range(seeds)) if is_integer(seeds) else list(seeds)  # type: ignore[arg-type]
    if not seed_list:
        raise GridError("give at least one seed")
    try:
        seed_list = [int(check_seed("seed", seed, allow_none=False) or 0) for seed in seed_list]
    except (TypeError, ValueError) as error:
        raise GridError(str(error)) from None
    if len(set(seed_list)) != len(seed_list):
        raise GridError(f"the seeds repeat a value: {seed_list}")
    budgets = _per_env("--n-timesteps", [n_timesteps] if isinstance(n_timesteps, int) else n_timesteps, envs)
    freqs = _per_env("--eval-freq", [eval_freq] if isinstance(eval_freq, int) else eval_freq, envs)
    if n_eval_episodes < 1:
        raise GridError(f"n_eval_episodes must be at least 1, got {n_eval_episodes}")
    cells = []
    for env_id, budget, freq in zip(envs, budgets, freqs):
        if budget < 1 or freq < 1:
            raise GridError(f"{env_id}: n_timesteps and eval_freq must be positive, got {budget} and {freq}")
        if freq > budget:
            raise GridError(f"{env_id}: eval_freq {freq} is larger than n_timesteps {budget}")
        for method in methods:
            config = resolve_method(
                method, env_id, hyperparams, n_timesteps=budget, overrides=overrides, variants=variant_entries
            )
            _check_env(config, method)
            note = zoo_entry_note(method, env_id)  # a Zoo entry not the env's own: said in the cell's source
            source = f"{config.file} (entry {config.entry})" + ("" if note is None else f"; {note}")
            for seed in seed_list:
                cells.append(
                    CellSpec(
                        method=method,
                        env_id=env_id,
                        seed=int(seed),
                        algo=algo_key(config),
                        hyperparams_yaml=config.to_yaml(),
                        source=source,
                        n_timesteps=budget,
                        eval_freq=freq,
                        n_eval_episodes=n_eval_episodes,
                    )
                )
    # Seed by seed: a grid's cells run in the order they are enqueued (Optuna gives a worker the lowest-numbered
    # WAITING trial), so a grid stopped part way holds the same seeds for every env and method (a paired design, at
    # most a seed's cells apart), not every seed of the first method and none of the last. The sort is stable: within
    # a seed, the envs and methods keep the command's order.
    position = {int(seed): index for index, seed in enumerate(seed_list)}
    return sorted(cells, key=lambda cell: position[cell.seed])


def _check_env(config: Any, method: str) -> None:
    """Make the method's env once and step it (:func:`sb3_ddpg_ext.run.build.probe_env`: its ``env_kwargs`` and
    wrappers), and refuse an action space the algorithms cannot act in (a ``Discrete`` one), HER on an env that is not
    a goal env and a goal env without ``is_success`` (:func:`sb3_ddpg_ext.run.goals.check_goal_task`): refused before
    anything runs, not by every worker."""
    from sb3_ddpg_ext.ddpg_arguments import UnsupportedActionSpaceError, check_action_space
    from sb3_ddpg_ext.run.build import probe_env
    from sb3_ddpg_ext.run.goals import check_goal_task

    try:
        check_action_space(probe_env(config))
    except UnsupportedActionSpaceError as error:
        raise GridError(f"{config.env_id}: {method} cannot run on this env: {error}") from None
    check_goal_task(config)


@dataclass
class CompareResult:
    """What :func:`run_comparison` did: the plan (cell keys ``enqueued``/``done``/``in_progress``), each cell's
    final state, and the report's files."""

    plan: dict[str, list[str]]
    states: dict[str, str]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """Every cell of the grid is done."""
        return all(state == "done" for state in self.states.values())


def run_comparison(
    cells: Sequence[CellSpec],
    output_dir: "str | os.PathLike[str]",
    storage: str | None = None,
    n_jobs: int = 1,
    num_threads: int | None = None,
    study_name: str = DEFAULT_STUDY,
    progress: bool = True,
    reps: int = DEFAULT_REPS,
    bootstrap_seed: int = 0,
    heartbeat_interval: int | None = None,
    grace_period: int | None = None,
    poll_interval: float = POLL_INTERVAL,
    run: bool = True,
    save_models: bool = False,
    thresholds: Mapping[str, float] | None = None,
    last_k: int = DEFAULT_LAST_K,
    margins: Mapping[str, float] | None = None,
) -> CompareResult:
    """
    Enqueue the grid's missing cells, run them with ``n_jobs`` workers here (others may join from other machines
    on the same storage) and write the report of every completed run in the study.

    :param cells: :func:`build_grid`
    :param output_dir: the output folder (the embedded ``study.db``, run folders and the report go there)
    :param storage: the storage URL (None: the embedded SQLite file)
    :param n_jobs: worker processes on this machine (0: none, only plan and report)
    :param num_threads: PyTorch threads of each (None: one, see :func:`sb3_ddpg_ext.distributed.plan_workers`; -1:
        PyTorch's default)
    :param study_name: the study
    :param progress: show the progress
    :param reps: bootstrap replications of the report's CIs
    :param bootstrap_seed: their seed
    :param heartbeat_interval: see :func:`sb3_ddpg_ext.distributed.open_database`
    :param grace_period: see :func:`sb3_ddpg_ext.distributed.open_database`
    :param poll_interval: seconds a worker waits between looks when other trials run
    :param run: False: write the report only
    :param save_models: keep each run's final model (``model.zip``) in its run folder
    :param thresholds: return thresholds by env for the time-to-threshold column, replacing
        :data:`sb3_ddpg_ext.compare.report.THRESHOLDS`
    :param last_k: evaluations averaged into a run's final score (:mod:`sb3_ddpg_ext.compare.verdicts`)
    :param margins: equivalence margins by env (:func:`sb3_ddpg_ext.compare.thresholds.margin_of`)
    :return: what it did
    """
    from sb3_ddpg_ext.distributed import run_workers

    output = Path(output_dir)
    if not run:  # a report reads the storage and writes nothing into it
        study = open_study_readonly(storage, output, study_name)
    else:
        study = open_study(storage, output, study_name, heartbeat_interval, grace_period)  # refused: nothing written
    output.mkdir(parents=True, exist_ok=True)
    plan = plan_grid(study, cells) if run else {"enqueued": [], "done": [], "in_progress": []}
    if progress and run:
        print(
            f"{len(cells)} runs: {len(plan['done'])} done, {len(plan['in_progress'])} running or queued earlier, "
            f"{len(plan['enqueued'])} enqueued now; {n_jobs} worker(s) here; study {study_name!r} in "
            f"{storage or output / 'study.db'}",
            flush=True,
        )
    for method, env_id in dict.fromkeys((cell.method, cell.env_id) for cell in cells):
        note = zoo_entry_note(method, env_id)  # which Zoo entry a zoo-* method took, where not the env's own
        if note is not None:
            print(note, flush=True)
    if run and n_jobs > 0:
        from sb3_ddpg_ext.compare.progress import GridProgress

        with GridProgress(study, cells, enabled=progress):
            run_workers(
                n_jobs,
                worker_main,
                num_threads=num_threads,
                storage_url=storage,
                output_dir=str(output),
                study_name=study_name,
                heartbeat_interval=heartbeat_interval,
                grace_period=grace_period,
                poll_interval=poll_interval,
                save_models=save_models,
                only=sorted(cell.key for cell in cells),
            )
    trials = cell_trials(study)
    states = {cell.key: cell_state(trials.get(cell.key, [])) for cell in cells}
    methods = list(dict.fromkeys(cell.method for cell in cells))
    files = write_report(
        study, output, methods, reps, bootstrap_seed, thresholds=thresholds, last_k=last_k, margins=margins
    )
    return CompareResult(plan, states, files)
