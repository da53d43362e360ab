"""
Progress over the grid: a thread of the planning process watches the study and shows each run's state (a rich
progress bar over the grid with a bar per running run on a terminal) and prints one line each time a run starts,
finishes or fails (what a log file keeps).
"""

import sys
import threading
from collections.abc import Sequence
from typing import Any

import optuna
from optuna.trial import TrialState

from sb3_ddpg_ext.common.validation import is_number
from sb3_ddpg_ext.compare.cell import CellSpec
from sb3_ddpg_ext.compare.grid import cell_state, cell_trials

__all__ = ["GridProgress"]


class GridProgress:
    """
    :param study: the study
    :param cells: the grid
    :param interval: seconds between two looks at the study
    :param enabled: False: print nothing
    """

    def __init__(self, study: optuna.Study, cells: Sequence[CellSpec], interval: float = 2.0, enabled: bool = True):
        self.study, self.cells, self.interval, self.enabled = study, list(cells), interval, enabled
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._states: dict[str, str] = {}
        self._progress: Any = None
        self._tasks: dict[str, Any] = {}

    def __enter__(self) -> "GridProgress":
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            console = Console(file=sys.stdout)
            self._progress = Progress(
                TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                console=console, transient=False, disable=not console.is_terminal,
            )  # fmt: skip
            self._progress.start()
            self._grid_task = self._progress.add_task("grid", total=len(self.cells))
            self._look()
            self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            self._stop.set()
            self._thread.join()
            self._look()
            self._progress.stop()

    def _print(self, text: str) -> None:
        if self._progress.console.is_terminal:
            self._progress.console.print(text)
        else:
            print(text, flush=True)

    def _watch(self) -> None:
        while not self._stop.wait(self.interval):
            try:
                self._look()
            except Exception as error:  # a busy database: look again later
                print(f"progress: {error}", file=sys.stderr)

    def _look(self) -> None:
        trials = cell_trials(self.study)
        done = 0
        for cell in self.cells:
            cell_list = trials.get(cell.key, [])
            state = cell_state(cell_list)
            done += state == "done"
            label = f"{cell.method} on {cell.env_id}, seed {cell.seed}"
            previous = self._states.get(cell.key)
            running = [t for t in cell_list if t.state == TrialState.RUNNING]
            if state == "running" and running:
                step = max(running[-1].intermediate_values, default=0)
                if cell.key not in self._tasks:
                    self._tasks[cell.key] = self._progress.add_task(f"  {label}", total=cell.n_timesteps)
                self._progress.update(self._tasks[cell.key], completed=step)
            elif cell.key in self._tasks:
                self._progress.remove_task(self._tasks.pop(cell.key))
            if (state != previous and previous is not None) or (previous is None and state in ("running", "done")):
                self._print(self._line(state, label, cell_list, done))
            self._states[cell.key] = state
        self._progress.update(self._grid_task, completed=done)

    def _line(self, state: str, label: str, trials: Sequence[Any], done: int) -> str:
        count = f"[{done}/{len(self.cells)}]"
        if state == "done":
            trial = next(t for t in trials if t.state == TrialState.COMPLETE)
            attrs = trial.user_attrs
            return (
                f"{count} done    {label}: final return {_number(attrs.get('result_final_return'), '.1f')}, "
                f"{_number(attrs.get('result_wall_time'), '.0f')} s, "
                f"{_number(attrs.get('result_steps_per_s'), '.0f')} steps/s"
            )
        if state == "failed":
            error = next((t.user_attrs.get("error") for t in reversed(trials) if t.user_attrs.get("error")), None)
            return f"{count} failed  {label}" + (f": {error}" if error else " (its worker stopped)")
        return f"{count} {state:7} {label}"


def _number(value: Any, spec: str) -> str:
    """A stored result as a number, or ``?`` for what is not one (a shared database anyone may write to)."""
    return format(float(value), spec) if is_number(value) else "?"
