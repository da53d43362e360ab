"""
One run of a comparison: a (method, env, seed) cell run through the run protocol
(:func:`sb3_ddpg_ext.run.protocol.run_protocol`) with ``compare``'s evaluation (:class:`CellEvaluation`: a
deterministic evaluation and the critic's bias every ``eval_freq`` env steps and at the end, timed), in its run folder
``OUTPUT/runs/<method>/<env>_seed<k>/``.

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

from stable_baselines3.common.callbacks import BaseCallback

from sb3_ddpg_ext.common.files import atomic_write_text
from sb3_ddpg_ext.common.validation import check_int, check_seed
from sb3_ddpg_ext.config import EntryConfig, HyperparamsError, parse_entry
from sb3_ddpg_ext.config.entry import algorithm_class
from sb3_ddpg_ext.config.yaml_io import MAX_FILE_BYTES, safe_load_yaml
from sb3_ddpg_ext.diagnostics import EvaluationResult, OverestimationCallback
from sb3_ddpg_ext.run.build import BuiltRun
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.protocol import Evaluator, run_protocol

__all__ = [
    "ALGO_KEYS",
    "CellError",
    "CellEvaluation",
    "CellSpec",
    "algo_key",
    "check_cell_attrs",
    "run_cell",
    "run_folder",
]

EVALUATIONS_FILE = "evaluations.json"


#: The algorithm keys a cell may name (a study names no class to import): ours, SB3's, sb3-contrib's.
ALGO_KEYS = ("ddpg_ext", "sb3-ddpg", "td3", "sac", "tqc", "crossq")
#: Longest env id and source text a stored cell may hold.
MAX_ENV_ID, MAX_SOURCE = 128, 4096


class CellError(HyperparamsError):
    """A stored cell that does not pass the command line's rules (a shared database anyone may write to)."""


def algo_key(config: EntryConfig) -> str:
    """:return: the key of the config's algorithm (one of :data:`ALGO_KEYS`)"""
    for key in ALGO_KEYS:  # the reader's own table of keys (sb3_ddpg_ext.config.entry.algorithm_class)
        if config.algo_class is algorithm_class(key):
            return key
    raise HyperparamsError(
        f"a comparison runs DDPG, TD3, SAC, TQC or CrossQ, not {config.algo_class.__name__}", config.file
    )


@dataclass(frozen=True)
class CellSpec:
    """
    Everything a worker needs to run a cell, as stored in its trial's user attributes (plain values).

    :param method: the method (:func:`sb3_ddpg_ext.compare.methods.list_methods`)
    :param env_id: the env
    :param seed: the seed
    :param algo: the algorithm key (:data:`ALGO_KEYS`)
    :param hyperparams_yaml: the resolved entry (:meth:`EntryConfig.to_yaml`)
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
        """
        :param attrs: a trial's user attributes
        :return: the cell, every value checked by the command line's rules (:func:`check_cell_attrs`)
        :raises CellError: naming the value refused
        """
        return cls(**check_cell_attrs(attrs))

    def config(self) -> EntryConfig:
        """:return: the entry, checked again by the reader"""
        if self.algo not in ALGO_KEYS:
            raise CellError(f"unknown algorithm key {self.algo!r} in the study: expected one of {ALGO_KEYS}")
        try:
            entries = safe_load_yaml(self.hyperparams_yaml)
        except ValueError as error:
            raise CellError(f"the cell's hyperparams_yaml is refused: {error}") from None
        if not isinstance(entries, dict) or not isinstance(entries.get(self.env_id), dict):
            raise CellError(f"the cell's hyperparams_yaml has no mapping for {self.env_id!r}")
        return parse_entry(entries[self.env_id], self.env_id, algo=self.algo, file=self.source, entry=self.env_id)


def check_cell_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """
    Check a stored cell by the command line's rules, before anything is removed or built: the method is one of
    :func:`~sb3_ddpg_ext.compare.methods.list_methods`, the env id a Gymnasium id, the seed a non-negative integer
    (NumPy integers accepted, booleans refused), the budget and protocol positive integers (``eval_freq`` at most
    ``n_timesteps``), the algorithm one of :data:`ALGO_KEYS`, the entry YAML that the safe reader parses.

    :param attrs: a trial's user attributes
    :return: the cell's fields, as Python values
    :raises CellError: naming the field and the value
    """
    from gymnasium.envs.registration import ENV_ID_RE

    from sb3_ddpg_ext.compare.methods import is_method, list_methods

    names = list(CellSpec.__dataclass_fields__)
    missing = [name for name in names if name not in attrs]
    if missing:
        raise CellError(f"the stored cell lacks {', '.join(missing)}")
    fields = {name: attrs[name] for name in names}
    try:
        if not isinstance(fields["method"], str) or not is_method(fields["method"]):
            raise ValueError(
                f"method must be one of {', '.join(list_methods())} (or METHOD@VARIANT), got {fields['method']!r}"
            )
        env_id = fields["env_id"]
        if not isinstance(env_id, str) or len(env_id) > MAX_ENV_ID or ENV_ID_RE.fullmatch(env_id) is None:
            raise ValueError(f"env_id must be a Gymnasium env id, got {str(env_id)[:MAX_ENV_ID]!r}")
        fields["seed"] = check_seed("seed", fields["seed"], allow_none=False)
        for name in ("n_timesteps", "eval_freq", "n_eval_episodes"):
            fields[name] = check_int(name, fields[name], minimum=1)
        if fields["eval_freq"] > fields["n_timesteps"]:
            raise ValueError(f"eval_freq {fields['eval_freq']} is larger than n_timesteps {fields['n_timesteps']}")
        if fields["algo"] not in ALGO_KEYS:
            raise ValueError(f"algo must be one of {', '.join(ALGO_KEYS)}, got {fields['algo']!r}")
        for name, limit in (("hyperparams_yaml", MAX_FILE_BYTES), ("source", MAX_SOURCE)):
            if not isinstance(fields[name], str) or len(fields[name]) > limit:
                raise ValueError(f"{name} must be a text of at most {limit} characters")
        entries = safe_load_yaml(fields["hyperparams_yaml"])
        if not isinstance(entries, dict) or not isinstance(entries.get(env_id), dict):
            raise ValueError(f"hyperparams_yaml has no mapping for {env_id!r}")
    except (TypeError, ValueError) as error:
        raise CellError(f"the stored cell is refused: {error}") from None
    cell = attrs.get("cell")
    key = f"{fields['method']}|{fields['env_id']}|{fields['seed']}"
    if cell is not None and cell != key:
        raise CellError(f"the stored cell is refused: its key {str(cell)[:200]!r} is not {key!r}")
    return fields


def run_folder(output_dir: "str | os.PathLike[str]", method: str, env_id: str, seed: int) -> RunFolder:
    """
    :return: the folder of a cell's run, ``OUTPUT/runs/<method>/<env>_seed<k>``
    :raises CellError: when it would resolve outside ``OUTPUT/runs/<method>/`` (a symbolic link on the way, a name
        that climbs out) or is itself a symbolic link
    """
    output = Path(output_dir).resolve()
    base = Path(output_dir) / "runs" / method
    path = base / f"{env_id}_seed{seed}"
    inside = base.resolve()
    if not inside.is_relative_to(output) or inside != output / "runs" / method:
        raise CellError(f"the run folders of {method} would be {inside}, outside {output / 'runs'}: refused")
    if path.is_symlink() or not path.resolve().is_relative_to(inside) or path.resolve() == inside:
        raise CellError(f"the run folder {path} leads outside {inside}: refused")
    return RunFolder(path)


def _plain(result: EvaluationResult) -> dict[str, Any]:
    return {key: (float(value) if isinstance(value, float) else value) for key, value in result.items()}


class CellEvaluation(Evaluator):
    """
    ``compare``'s evaluation: every ``eval_freq`` env steps and at the end, deterministic episodes with the critic's
    bias (:class:`~sb3_ddpg_ext.diagnostics.OverestimationCallback`), each appended to the run folder's
    ``evaluations.json`` (rewritten atomically) with its ``train_wall_time``; the results are the last evaluation's
    and the run's times.

    :param eval_freq: env steps between evaluations
    :param n_eval_episodes: episodes of each evaluation
    :param on_evaluation: called after each evaluation (the worker reports it to the study)
    """

    def __init__(
        self, eval_freq: int, n_eval_episodes: int, on_evaluation: Callable[[EvaluationResult], None] | None = None
    ):
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.on_evaluation = on_evaluation
        #: the evaluations, as plain values
        self.evaluations: list[dict[str, Any]] = []
        self.folder: RunFolder | None = None
        self.start = time.perf_counter()

    def callbacks(self, run: BuiltRun, folder: RunFolder | None) -> list[BaseCallback]:
        assert run.eval_env is not None
        self.folder = folder
        return [
            OverestimationCallback(
                run.eval_env,
                eval_freq=self.eval_freq,
                n_eval_episodes=self.n_eval_episodes,
                on_evaluation=self.evaluated,
            )
        ]

    def started(self) -> None:
        self.start = time.perf_counter()

    def evaluated(self, result: EvaluationResult) -> None:
        """:param result: an evaluation, recorded"""
        plain = _plain(result)
        # Training wall time up to this evaluation: the time since learn() started, every evaluation's time taken out
        eval_so_far = sum(float(e["time"]) for e in self.evaluations) + float(plain["time"])
        plain["train_wall_time"] = max(time.perf_counter() - self.start - eval_so_far, 0.0)
        self.evaluations.append(plain)
        if self.folder is not None:
            atomic_write_text(self.folder.path / EVALUATIONS_FILE, json.dumps(self.evaluations, indent=1))
        if self.on_evaluation is not None:
            self.on_evaluation(result)

    def final(self, run: BuiltRun, learn_time: float) -> dict[str, Any]:
        last = self.evaluations[-1]  # the callback's evaluation at the end of training
        eval_time = sum(float(evaluation["time"]) for evaluation in self.evaluations)
        train_time = max(learn_time - eval_time, 1e-9)
        return {
            "final_return": last["mean_return"],
            "final_success_rate": last.get("success_rate"),
            "final_bias": last["bias"],
            # the bias of the critics' minimum, the value TD3's target uses (the one critic's bias with one critic)
            "final_min_critics_bias": last.get("min_critics_bias", last["bias"]),
            "wall_time": learn_time,
            "eval_time": eval_time,
            "train_time": train_time,
            "steps_per_s": run.model.num_timesteps / train_time,
            "n_timesteps": int(run.model.num_timesteps),
        }


def run_cell(
    spec: CellSpec,
    output_dir: "str | os.PathLike[str]",
    on_evaluation: Callable[[EvaluationResult], None] | None = None,
    save_model: bool = False,
) -> dict[str, Any]:
    """
    Train and evaluate one cell through the run protocol (a previous attempt's folder is replaced).

    :param spec: the cell
    :param output_dir: the comparison's output folder
    :param on_evaluation: called after each evaluation (the worker reports it to the study)
    :param save_model: keep the final model in the run folder (``model.zip``; our DDPG's holds its manifest, SB3's
        and sb3-contrib's algorithms' are SB3's zip, loaded by unpickling only), with ``vecnormalize.pkl`` when the
        env is normalised, each whole or absent (the protocol's one save; a full disk marks the run failed)
    :return: the results: ``final_return``, ``final_success_rate`` (the last evaluation's ``success_rate``: None
        for an env that reports no ``is_success``), ``wall_time`` (seconds, evaluations included), ``eval_time``,
        ``train_time``, ``steps_per_s`` (env steps per second of training, evaluations excluded), ``n_timesteps``,
        ``evaluations`` (list of :class:`~sb3_ddpg_ext.diagnostics.EvaluationResult` as dicts, each with
        ``train_wall_time``: seconds of training up to it since ``learn`` started, evaluations excluded)
    """
    check_cell_attrs(spec.to_attrs())  # the command line's rules, before anything is removed or built
    config = spec.config()
    folder = run_folder(output_dir, spec.method, spec.env_id, spec.seed)
    if folder.path.exists():  # an attempt killed or failed before
        shutil.rmtree(folder.path)
    evaluation = CellEvaluation(spec.eval_freq, spec.n_eval_episodes, on_evaluation=on_evaluation)
    outcome = run_protocol(
        config,
        evaluation,
        spec.seed,
        folder,
        info={
            "method": spec.method,
            "n_timesteps": spec.n_timesteps,
            "eval_freq": spec.eval_freq,
            "n_eval_episodes": spec.n_eval_episodes,
        },
        n_timesteps=spec.n_timesteps,
        save=save_model,
        verbose=0,
    )
    return {**outcome.results, "evaluations": evaluation.evaluations}
