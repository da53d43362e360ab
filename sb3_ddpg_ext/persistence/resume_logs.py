"""
What a resumed run keeps of the files its first part wrote: SB3's ``progress.csv``, the Monitors' ``N.monitor.csv``
and ``evaluations.npz``, cut back to the checkpoint, so that the resumed run's files read as one run's.

SB3's CSV logger and Monitor open their files with ``"w"`` (truncating them) when a run starts; a resumed run must
never pass through a moment where a file is cut back and its kept rows not yet written again (a kill there loses
them). So this module reads the rows up to the checkpoint first; the resumed Monitors open their files to append
(``override_existing=False``: nothing is truncated) and the logger's CSV output opens a temporary file beside
``progress.csv`` (:meth:`KeptLogs.logger`); :meth:`KeptLogs.restore` then writes each file's kept rows to a temporary
file in the same folder, fsyncs it and renames it over the file (``os.replace``, atomic), and the writers go on
appending to the new file. A kill at any moment leaves each file as the first part wrote it or cut back whole.
Written by hand: neither SB3 nor the Zoo resumes these files.
"""

import csv
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.logger import CSVOutputFormat, Logger, configure
from stable_baselines3.common.monitor import Monitor

from sb3_ddpg_ext.common.files import atomic_write_text

__all__ = ["PROGRESS_TMP", "KeptLogs"]

#: the temporary file beside ``progress.csv`` that a resumed run's CSV output writes into until :meth:`KeptLogs.restore`
#: renames it over ``progress.csv`` (a fixed name: a resume killed before that leaves one, which the next replaces)
PROGRESS_TMP = ".progress.csv.resuming"


def _monitor_of(env: Any) -> Monitor | None:
    while env is not None:
        if isinstance(env, Monitor):
            return env
        env = getattr(env, "env", None)
    return None


@dataclass
class KeptLogs:
    """
    The logs of a run up to a checkpoint.

    :param step: the checkpoint's step
    :param progress_header: ``progress.csv``'s columns
    :param progress_rows: its rows up to ``step`` (as written)
    :param monitor_rows: each Monitor file's data rows (all of them: the restored Monitors say how many to keep)
    :param evaluations: ``evaluations.npz``'s arrays up to ``step``
    :param monitor_headers: each Monitor file's first two lines (its JSON header and its columns), as written
    :param run_dir: the run's folder
    """

    step: int
    progress_header: list[str] = field(default_factory=list)
    progress_rows: list[str] = field(default_factory=list)
    monitor_rows: dict[str, list[str]] = field(default_factory=dict)
    evaluations: dict[str, np.ndarray] = field(default_factory=dict)
    monitor_headers: dict[str, list[str]] = field(default_factory=dict)
    run_dir: Path | None = None

    @classmethod
    def read(cls, run_dir: "str | os.PathLike[str]", step: int) -> "KeptLogs":
        """
        :param run_dir: the run's folder
        :param step: the step of the checkpoint resumed from
        :return: the logs up to it
        """
        run_dir = Path(run_dir)
        kept = cls(step, run_dir=run_dir)
        progress = run_dir / "progress.csv"
        lines = progress.read_text().splitlines() if progress.is_file() else []
        if lines:
            kept.progress_header = next(csv.reader([lines[0]]))
            if "time/total_timesteps" in kept.progress_header:
                column = kept.progress_header.index("time/total_timesteps")
                for line in lines[1:]:
                    values = next(csv.reader([line]), [])
                    if column < len(values) and values[column] and float(values[column]) <= step:
                        kept.progress_rows.append(line + "\n")
        for path in sorted(run_dir.glob("*.monitor.csv")):  # the first two lines are Monitor's header
            lines = [line + "\n" for line in path.read_text().splitlines()]
            kept.monitor_headers[path.name], kept.monitor_rows[path.name] = lines[:2], lines[2:]
        evaluations = run_dir / "evaluations.npz"
        if evaluations.is_file():
            with np.load(evaluations) as data:
                arrays = {key: data[key] for key in data.files}
            keep = arrays["timesteps"] <= step
            kept.evaluations = {key: value[keep] for key, value in arrays.items()}
        return kept

    def logger(self, format_strings: list[str]) -> Logger:
        """
        SB3's logger for the resumed run, in the run's folder, whose CSV output writes into :data:`PROGRESS_TMP`
        (``progress.csv`` is left as it is until :meth:`restore` renames the new file, holding the kept rows, over
        it).

        :param format_strings: SB3's output formats (``"csv"``, ``"tensorboard"``, ``"stdout"``)
        :return: the logger
        """
        assert self.run_dir is not None, "KeptLogs.read gives the run folder"
        logger = configure(str(self.run_dir), [name for name in format_strings if name != "csv"])
        if "csv" in format_strings:
            logger.output_formats.append(CSVOutputFormat(str(self.run_dir / PROGRESS_TMP)))
        return logger

    def restore(self, model: BaseAlgorithm, eval_callback: EvalCallback | None = None) -> None:
        """
        Write the kept rows into the new files, each cut back atomically (see the module's documentation), and put
        the evaluation history back, after the model, its logger (:meth:`logger`) and its envs (Monitors appending)
        are set up for the resumed run.

        :param model: the resumed model (its logger configured, its envs restored)
        :param eval_callback: the run's evaluation callback, if any
        """
        for output in model.logger.output_formats:
            if isinstance(output, CSVOutputFormat) and self.run_dir is not None:
                target = self.run_dir / "progress.csv"
                if Path(output.file.name).resolve() == target.resolve():  # a logger not of :meth:`logger`
                    raise ValueError(f"the resumed run's CSV output writes {target} in place: use KeptLogs.logger")
                output.file.seek(0)
                output.file.truncate()
                if self.progress_header:
                    writer = io.StringIO()
                    csv.writer(writer, lineterminator="\n").writerow(self.progress_header)
                    output.file.write(writer.getvalue())
                    output.file.writelines(self.progress_rows)
                    output.keys = list(self.progress_header)
                output.file.flush()
                os.fsync(output.file.fileno())
                os.replace(output.file.name, target)  # the handle goes on writing the renamed file
        env = model.get_env()
        for sub_env in getattr(env, "envs", []) if env is not None else []:
            monitor = _monitor_of(sub_env)
            if monitor is None or monitor.results_writer is None:
                continue
            writer_ = monitor.results_writer
            path = Path(writer_.file_handler.name)
            rows = self.monitor_rows.get(path.name, [])
            header = self.monitor_headers.get(path.name) or _monitor_header(monitor, writer_)
            kept_rows = rows[: len(monitor.get_episode_rewards())]
            # Whole or not at all: the kept rows go to a temporary file, fsynced, renamed over the Monitor file
            atomic_write_text(path, "".join([*header, *kept_rows]))
            fieldnames = writer_.logger.fieldnames
            writer_.file_handler.close()
            writer_.file_handler = open(path, "a", newline="\n")  # as Monitor opens it; Monitor closes it
            writer_.logger = csv.DictWriter(writer_.file_handler, fieldnames=fieldnames)
        if eval_callback is not None:
            n_envs = model.n_envs or 1
            eval_callback.n_calls = model.num_timesteps // n_envs
            if self.evaluations:
                eval_callback.evaluations_timesteps = self.evaluations["timesteps"].tolist()
                eval_callback.evaluations_results = [list(row) for row in self.evaluations["results"]]
                eval_callback.evaluations_length = [list(row) for row in self.evaluations["ep_lengths"]]
                if "successes" in self.evaluations:
                    eval_callback.evaluations_successes = [list(row) for row in self.evaluations["successes"]]
                means = [float(np.mean(row)) for row in self.evaluations["results"]]
                eval_callback.best_mean_reward = max(means) if means else -np.inf
                eval_callback.last_mean_reward = means[-1] if means else -np.inf


def _monitor_header(monitor: Monitor, writer: Any) -> list[str]:
    """The two header lines SB3's Monitor writes (for a Monitor file the first part did not leave)."""
    spec = getattr(monitor.env, "spec", None)
    columns = io.StringIO()
    csv.DictWriter(columns, fieldnames=writer.logger.fieldnames).writeheader()  # as Monitor writes it
    return [f"#{json.dumps({'t_start': monitor.t_start, 'env_id': str(spec and spec.id)})}\n", columns.getvalue()]
