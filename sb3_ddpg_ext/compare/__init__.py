"""
Side-by-side comparison of methods (our DDPG, presets, the Zoo's settings) over envs and seeds, on the distributed
engine, with a report of tables (rliable) and plots. ``sb3-ddpg-ext compare`` is :func:`run_comparison` behind an
argument parser.

* :mod:`~sb3_ddpg_ext.compare.comparison`: :func:`build_grid` and :func:`run_comparison`, the command's whole;
* :mod:`~sb3_ddpg_ext.compare.methods`: what a method name means;
* :mod:`~sb3_ddpg_ext.compare.cell`: one cell's run (build path, evaluations, bias, timing, run folder);
* :mod:`~sb3_ddpg_ext.compare.grid`: the grid on Optuna's storage (plan, workers, heartbeat, retries);
* :mod:`~sb3_ddpg_ext.compare.report`, :mod:`~sb3_ddpg_ext.compare.verdicts` and :mod:`~sb3_ddpg_ext.compare.plots`:
  CSV, Markdown, PNG;
* :mod:`~sb3_ddpg_ext.compare.progress`: the progress bar over the grid.
"""

from sb3_ddpg_ext.compare.comparison import CompareResult, build_grid, run_comparison
from sb3_ddpg_ext.compare.grid import GridError
from sb3_ddpg_ext.compare.methods import list_methods, resolve_method

__all__ = ["CompareResult", "GridError", "build_grid", "list_methods", "resolve_method", "run_comparison"]
