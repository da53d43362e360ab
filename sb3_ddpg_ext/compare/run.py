"""
One run of a comparison: a (method, env, seed) cell built on the build path, trained with a deterministic evaluation
and the critic's bias every ``eval_freq`` steps, timed, in its run folder ``OUTPUT/runs/<method>/<env>_seed<k>/``.

The run folder (written through :class:`sb3_ddpg_ext.run.folder.RunFolder`) holds ``run.yml`` (status, results),
``hyperparams.yml`` (the resolved entry), ``evaluations.json`` (rewritten atomically after each evaluation) and the
training env's Monitor file, and with ``--save-models`` the final ``model.zip`` (and ``vecnormalize.pkl``). The study
holds the same results (the report reads them from there, so that runs made on other machines count).
"""

import json
import os
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.vec_env import VecNormalize

from sb3_ddpg_ext.common.files import atomic_write_text
from sb3_ddpg_ext.config import HyperparamsError, ZooConfig, parse_entry
from sb3_ddpg_ext.config.entry import algorithm_class
from sb3_ddpg_ext.diagnostics import EvaluationResult, OverestimationCallback
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.lifecycle import RunLifecycle

__all__ = ["ALGO_KEYS", "CellSpec", "algo_key", "run_cell", "run_folder"]

EVALUATIONS_FILE = "evaluations.json"


#: The algorithm keys a cell may name (a study names no class to import).
ALGO_KEYS = ("ddpg_ext", "sb3-ddpg", "td3", "sac")


def algo_key(config: ZooConfig) -> str:
    """:return: the key of the config's algorithm (one of :data:`ALGO_KEYS`)"""
    for key in ALGO_KEYS:  # the reader's own table of keys (sb3_ddpg_ext.config.entry.algorithm_class)
        if config.algo_class is algorithm_class(key):
            return key
    raise HyperparamsError(f"a comparison runs DDPG, TD3 or SAC, not {config.algo_class.__name__}", config.file)


@dataclass(frozen=True)
class CellSpec:
    """
    Everything a worker needs to run a cell, as stored in its trial's user attributes (plain values).

    :param method: the method (:func:`sb3_ddpg_ext.compare.methods.list_methods`)
    :param env_id: the env
    :param seed: the seed
    :param algo: the algorithm key (:data:`ALGO_KEYS`)
    :param hyperparams_yaml: the resolved entry (:meth:`ZooConfig.to_yaml`)
    :param source: where the entry came from (file and entry name)
    :param n_timesteps: the budget
    :param eval_freq: evaluate every this many env steps
    :param n_eval_episodes: episodes per evaluation
    """

    method: str
    env_id: str
    seed: int
    algo: str
    hyperparams_yaml: str
    source: str
    n_timesteps: int
    eval_freq: int
    n_eval_episodes: int

    @property
    def key(self) -> str:
        """``method|env|seed``: the cell's identity in the study"""
        return f"{self.method}|{self.env_id}|{self.seed}"

    def to_attrs(self) -> dict[str, Any]:
        """:return: the user attributes of the cell's trial"""
        return {"cell": self.key, **self.__dict__}

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any]) -> "CellSpec":
        """:param attrs: a trial's user attributes; :return: the cell"""
        names = cls.__dataclass_fields__
        return cls(**{name: attrs[name] for name in names})

    def config(self) -> ZooConfig:
        """:return: the entry, checked again by the reader"""
        if self.algo not in ALGO_KEYS:
            raise HyperparamsError(f"unknown algorithm key {self.algo!r} in the study: expected one of {ALGO_KEYS}")
        entry = yaml.safe_load(self.hyperparams_yaml)[self.env_id]
        return parse_entry(entry, self.env_id, algo=self.algo, file=self.source, entry=self.env_id)


def run_folder(output_dir: "str | os.PathLike[str]", method: str, env_id: str, seed: int) -> RunFolder:
    """:return: the folder of a cell's run, ``OUTPUT/runs/<method>/<env>_seed<k>``"""
    return RunFolder(Path(output_dir) / "runs" / method / f"{env_id}_seed{seed}")


def _plain(result: EvaluationResult) -> dict[str, Any]:
    return {key: (float(value) if isinstance(value, float) else value) for key, value in result.items()}


def run_cell(
    spec: CellSpec,
    output_dir: "str | os.PathLike[str]",
    on_evaluation: Callable[[EvaluationResult], None] | None = None,
    save_model: bool = False,
) -> dict[str, Any]:
    """
    Train and evaluate one cell (a previous attempt's folder is replaced).

    :param spec: the cell
    :param output_dir: the comparison's output folder
    :param on_evaluation: called after each evaluation (the worker reports it to the study)
    :param save_model: keep the final model in the run folder (``model.zip``; our DDPG's holds its manifest, SB3's
        algorithms' are SB3's zip), with ``vecnormalize.pkl`` when the env is normalised
    :return: the results: ``final_return``, ``wall_time`` (seconds, evaluations included), ``eval_time``,
        ``train_time``, ``steps_per_s`` (env steps per second of training, evaluations excluded), ``n_timesteps``,
        ``evaluations`` (list of :class:`~sb3_ddpg_ext.diagnostics.EvaluationResult` as dicts, each with
        ``train_wall_time``: seconds of training up to it since ``learn`` started, evaluations excluded)
    """
    config = spec.config()
    folder = run_folder(output_dir, spec.method, spec.env_id, spec.seed)
    if folder.path.exists():  # an attempt killed or failed before
        shutil.rmtree(folder.path)
    folder.path.mkdir(parents=True)
    folder.begin(
        config,
        spec.seed,
        method=spec.method,
        n_timesteps=spec.n_timesteps,
        eval_freq=spec.eval_freq,
        n_eval_episodes=spec.n_eval_episodes,
    )
    evaluations: list[dict[str, Any]] = []
    clock = {"start": time.perf_counter()}

    def evaluated(result: EvaluationResult) -> None:
        plain = _plain(result)
        # Training wall time up to this evaluation: the time since learn() started, every evaluation's time taken out
        eval_so_far = sum(float(e["time"]) for e in evaluations) + float(plain["time"])
        plain["train_wall_time"] = max(time.perf_counter() - clock["start"] - eval_so_far, 0.0)
        evaluations.append(plain)
        atomic_write_text(folder.path / EVALUATIONS_FILE, json.dumps(evaluations, indent=1))
        if on_evaluation is not None:
            on_evaluation(result)

    with RunLifecycle(folder) as run_life:
        run = run_life.build(config, spec.seed, verbose=0)
        assert run.eval_env is not None
        evaluator = OverestimationCallback(
            run.eval_env, eval_freq=spec.eval_freq, n_eval_episodes=spec.n_eval_episodes, on_evaluation=evaluated
        )
        start = clock["start"] = time.perf_counter()
        run_life.learn(spec.n_timesteps, [*run.callbacks, evaluator], progress_bar=False)
        wall_time = time.perf_counter() - start
        if save_model:
            run.model.save(folder.model_file)  # our DDPG writes its manifest into the zip (persistence.manifest)
            env = run.model.get_env()
            if isinstance(env, VecNormalize):
                env.save(str(folder.vecnormalize_file))
        eval_time = sum(float(evaluation["time"]) for evaluation in evaluations)
        train_time = max(wall_time - eval_time, 1e-9)
        results = {
            "final_return": evaluations[-1]["mean_return"],
            "final_bias": evaluations[-1]["bias"],
            "wall_time": wall_time,
            "eval_time": eval_time,
            "train_time": train_time,
            "steps_per_s": run.model.num_timesteps / train_time,
            "n_timesteps": int(run.model.num_timesteps),
        }
        run_life.complete(**results)
    return {**results, "evaluations": evaluations}
