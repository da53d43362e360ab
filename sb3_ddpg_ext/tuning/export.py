"""
The output folder of a search:

=============================  ========================================================================================
``best_hyperparams.yml``       the best complete trial as a Zoo-format entry, ``{env_id: {...}}``: the entry the search
                               started from with the trial's parameters (``sb3-ddpg-ext train --hyperparams FILE`` and
                               the Zoo's ``--conf-file FILE`` take it as is); read back by the safe reader before it
                               is kept
``trials.csv``                 every trial (``study.trials_dataframe()``): number, state, value, parameters, user
                               attributes (``fail_reason``, ``hyperparams``, ``worker``...)
``history.png|html``           Optuna's optimisation history
``importances.png|html``       parameter importances (needs two complete trials)
``parallel_coordinates.*``     parallel coordinates of the parameters against the value
``plotly.min.js``              the plotly library the HTML files share (they open offline)
``study.db``                   the embedded storage (without ``--storage``)
=============================  ========================================================================================

PNG through Optuna's matplotlib backend (``Agg``), HTML through plotly's ``to_html``. Every file is written
atomically (:func:`sb3_ddpg_ext.common.files.atomic_write_bytes`: a temporary file in the folder, then renamed), so
a full disk leaves the previous file or none, and no temporary file.
"""

import io
import os
import warnings
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.common.files import atomic_write_bytes, atomic_write_text
from sb3_ddpg_ext.config import ZooConfig, read_hyperparams
from sb3_ddpg_ext.tuning.space import SearchSpace

__all__ = ["BEST_FILE", "CSV_FILE", "PLOTS", "best_entry", "export_study"]

BEST_FILE = "best_hyperparams.yml"
CSV_FILE = "trials.csv"
#: Plot name -> Optuna's function name (in ``optuna.visualization`` and ``optuna.visualization.matplotlib``)
PLOTS = {
    "history": "plot_optimization_history",
    "importances": "plot_param_importances",
    "parallel_coordinates": "plot_parallel_coordinate",
}


def best_entry(study: Any, config: ZooConfig, space: SearchSpace) -> "tuple[Any, str] | None":
    """
    :return: the best complete trial and its entry as Zoo-format YAML (with a comment saying where it comes from), or
        None without a complete trial
    """
    complete = [t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE" and t.value is not None]
    if not complete:
        return None
    best = max(complete, key=lambda t: t.value)
    entry = config.with_overrides(space.to_overrides(best.params, config.hyperparams))
    header = (
        f"# Best trial of the study {study.study_name!r} (sb3-ddpg-ext tune): trial {best.number}, mean return "
        f"{best.value:.2f}\n# over {len(complete)} complete trials, at n_timesteps {entry.n_timesteps}; train it with\n"
        f"#   sb3-ddpg-ext train --env {entry.env_id} --hyperparams {BEST_FILE}\n"
    )
    return best, header + entry.to_yaml()


#: The plotly library the HTML files load from their folder (plotly's include_plotlyjs="directory")
PLOTLY_JS = "plotly.min.js"


def _write_html(figure: Any, path: Path) -> None:
    """The HTML file and the plotly library beside it, each written whole (plotly's own write_html is not)."""
    from plotly.offline import get_plotlyjs

    library = path.with_name(PLOTLY_JS)
    script = get_plotlyjs()
    if not library.is_file() or library.stat().st_size != len(script.encode("utf-8")):  # absent, or not whole
        atomic_write_text(library, script)
    atomic_write_text(path, figure.to_html(include_plotlyjs="directory"))


def _write_png(axes: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    figure = axes.figure if hasattr(axes, "figure") else axes.flat[0].figure
    figure.set_size_inches(10, 6)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    plt.close(figure)
    atomic_write_bytes(path, buffer.getvalue())


def export_study(
    study: Any, config: ZooConfig, space: SearchSpace, output_dir: "str | os.PathLike[str]"
) -> tuple[dict[str, Path], list[str]]:
    """
    Write the output folder's files (see the module's documentation).

    :param study: the study
    :param config: the entry the search started from
    :param space: the search space
    :param output_dir: the folder
    :return: the files written (by name) and a message for each one skipped
    """
    import matplotlib

    matplotlib.use("Agg")
    import optuna

    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    messages: list[str] = []

    trials = study.get_trials(deepcopy=False)
    if trials:
        files["csv"] = out / CSV_FILE
        atomic_write_text(files["csv"], study.trials_dataframe().to_csv(index=False))
    best = best_entry(study, config, space)
    if best is None:
        messages.append(f"no complete trial yet: {BEST_FILE} not written")
    else:
        files["best"] = out / BEST_FILE
        atomic_write_text(files["best"], best[1])
        read_hyperparams(config.env_id, files["best"])  # what train will read: checked before it is reported

    n_complete = sum(1 for t in trials if t.state.name == "COMPLETE")
    for name, function in PLOTS.items():
        needed = 2 if name == "importances" else 1
        if n_complete < needed:
            messages.append(f"{name} plot skipped: it needs {needed} complete trial(s), the study has {n_complete}")
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                warnings.simplefilter("ignore", UserWarning)  # few trials: "inaccurate importance", flat axes
                axes = getattr(optuna.visualization.matplotlib, function)(study)
                _write_png(axes, out / f"{name}.png")
                figure = getattr(optuna.visualization, function)(study)
                _write_html(figure, out / f"{name}.html")
        except (ValueError, RuntimeError, ImportError, ZeroDivisionError) as error:
            messages.append(f"{name} plot skipped: {type(error).__name__}: {error}")
            continue
        files[f"{name}.png"] = out / f"{name}.png"
        files[f"{name}.html"] = out / f"{name}.html"
    return files, messages
