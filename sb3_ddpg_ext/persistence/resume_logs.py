"""
What a resumed run keeps of the files its first part wrote: SB3's ``progress.csv``, the Monitors' ``N.monitor.csv``
and ``evaluations.npz``, cut back to the checkpoint, so that the resumed run's files read as one run's.

SB3's CSV logger and Monitor open their files with ``"w"`` (truncating them) when a run starts; this module reads the
rows up to the checkpoint before that, and writes them back into the new files' handles after. Written by hand:
neither SB3 nor the Zoo resumes these files.
"""

import csv
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.logger import CSVOutputFormat
from stable_baselines3.common.monitor import Monitor

__all__ = ["KeptLogs"]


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
    """

    step: int
    progress_header: list[str] = field(default_factory=list)
    progress_rows: list[str] = field(default_factory=list)
    monitor_rows: dict[str, list[str]] = field(default_factory=dict)
    evaluations: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def read(cls, run_dir: "str | os.PathLike[str]", step: int) -> "KeptLogs":
        """
        :param run_dir: the run's folder
        :param step: the step of the checkpoint resumed from
        :return: the logs up to it
        """
        run_dir = Path(run_dir)
        kept = cls(step)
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
            kept.monitor_rows[path.name] = [line + "\n" for line in path.read_text().splitlines()[2:]]
        evaluations = run_dir / "evaluations.npz"
        if evaluations.is_file():
            with np.load(evaluations) as data:
                arrays = {key: data[key] for key in data.files}
            keep = arrays["timesteps"] <= step
            kept.evaluations = {key: value[keep] for key, value in arrays.items()}
        return kept

    def restore(self, model: BaseAlgorithm, eval_callback: EvalCallback | None = None) -> None:
        """
        Write the kept rows into the new files and put the evaluation history back, after the model, its logger
        and its envs are set up for the resumed run.

        :param model: the resumed model (its logger configured, its envs restored)
        :param eval_callback: the run's evaluation callback, if any
        """
        for output in model.logger.output_formats:
            if isinstance(output, CSVOutputFormat) and self.progress_header:
                output.file.seek(0)
                output.file.truncate()
                writer = io.StringIO()
                csv.writer(writer, lineterminator="\n").writerow(self.progress_header)
                output.file.write(writer.getvalue())
                output.file.writelines(self.progress_rows)
                output.file.flush()
                output.keys = list(self.progress_header)
        env = model.get_env()
        for index, sub_env in enumerate(getattr(env, "envs", []) if env is not None else []):
            monitor = _monitor_of(sub_env)
            rows = self.monitor_rows.get(f"{index}.monitor.csv")
            if monitor is None or rows is None or monitor.results_writer is None:
                continue
            kept_rows = rows[: len(monitor.get_episode_rewards())]
            monitor.results_writer.file_handler.writelines(kept_rows)
            monitor.results_writer.file_handler.flush()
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
