"""
The output folder of a search:

=============================  ========================================================================================
``best_hyperparams.yml``       the best complete trial as a Zoo-format entry, ``{env_id: {...}}``: the entry the search
                               started from with the trial's parameters (``sb3-ddpg-ext train --hyperparams FILE`` and
                               the Zoo's ``--conf-file FILE`` take it as is); read back by the safe reader before it
                               is kept. Its comment says ``status: tuned`` with the held-out check's result (mean and
                               IQM with CIs over seeds the search never used, :mod:`.final_check`), or ``status:
                               searched`` without a check, and the command of the search
``final_check.json``           the best trial's held-out check (seeds, per-seed returns, mean and IQM with CIs)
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
a full disk leaves the previous file or none, and no temporary file. ``best_hyperparams.yml`` is read back by the
package's reader from its temporary file, before anything of the folder is written: an entry the reader refuses
leaves the previous files as they were. Text from the study that reaches the entry's comment is escaped to one line
(:func:`comment_text`), so a stored value cannot add a line, let alone a YAML key, to the file.
"""

import contextlib
import io
import os
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.common.files import atomic_write_bytes, atomic_write_text
from sb3_ddpg_ext.config import HyperparamsError, ZooConfig, read_hyperparams
from sb3_ddpg_ext.tuning.settings import FINAL_SEED_BASE, TuningError
from sb3_ddpg_ext.tuning.space import SearchSpace

__all__ = ["BEST_FILE", "CSV_FILE", "PLOTS", "best_entry", "comment_text", "export_study"]

BEST_FILE = "best_hyperparams.yml"
CSV_FILE = "trials.csv"
FINAL_CHECK_FILE = "final_check.json"
#: Plot name -> Optuna's function name (in ``optuna.visualization`` and ``optuna.visualization.matplotlib``)
PLOTS = {
    "history": "plot_optimization_history",
    "importances": "plot_param_importances",
    "parallel_coordinates": "plot_parallel_coordinate",
}


def comment_text(text: Any) -> str:
    """
    :param text: what a comment line of the entry says (from a study, a path, a command line)
    :return: the text with every character that is not printable (line breaks of any kind, YAML's included, and
        other control characters) escaped as Python does (``\\n``, ``\\x85``, ``\\u2028``), so it stays one line
    """
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in str(text))


def _ci(values: Any) -> str:
    point, low, high = values
    return f"{point:.2f} [{low:.2f}, {high:.2f}]"


def _ordinal(n: int) -> str:
    """:return: ``2nd``, ``3rd``, ``11th``, ``22nd``, ..."""
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def best_entry(
    study: Any,
    config: ZooConfig,
    space: SearchSpace,
    settings: Any = None,
    held_out: "Mapping[str, Any] | None" = None,
) -> "tuple[Any, str] | None":
    """
    :param study: the study
    :param config: the entry the search started from
    :param space: the search space
    :param settings: the search (:class:`~sb3_ddpg_ext.tuning.settings.TuneSettings`), for the command it names
    :param held_out: the best trial's final check (:func:`sb3_ddpg_ext.tuning.final_check.held_out_result`): the
        entry is then written ``status: tuned`` with that result; without it, ``status: searched`` with the search's
        value (selected as the best of many, so biased upwards)
    :return: the written trial (:func:`~sb3_ddpg_ext.tuning.final_check.written_trial`: the best complete trial, or
        the candidate the final check chose) and its entry as Zoo-format YAML (with a comment saying where it comes
        from), or None without a complete trial
    """
    from sb3_ddpg_ext.tuning.final_check import candidate_trials, written_trial

    ranked = candidate_trials(study, None)
    if not ranked:
        return None
    best = written_trial(ranked, held_out)
    rank = ranked.index(best) + 1
    entry = config.with_overrides(space.to_overrides(best.params, config.hyperparams))
    # the search's seeds (open_study checked that each trial's claim is these), not the text a trial stores
    seeds = settings.trial_seeds if settings is not None else best.user_attrs.get("seeds", [])
    how = settings.trial_aggregate if settings is not None else "mean"
    place = "the best" if rank == 1 else f"the {_ordinal(rank)} best"
    search = (
        f"search value {best.value:.2f} ({how} of the final returns of seeds {seeds}) of trial {best.number}, {place} "
        f"of {len(ranked)} complete trials of the study {study.study_name!r}"
    )
    command = settings.command() if settings is not None else "sb3-ddpg-ext tune ..."
    if held_out is not None and held_out.get("trial") == best.number:
        held = held_out["seeds"]
        lines = [
            f"status: tuned. Held-out check: retrained on seeds {held[0]}..{held[-1]}, which the search never used,",
            f"{held_out['n_timesteps']} steps each, final evaluation of {held_out['n_eval_episodes']} deterministic "
            "episode(s):",
            f"  mean return {_ci(held_out['mean'])}, IQM {_ci(held_out['iqm'])} (95% stratified-bootstrap CIs, "
            f"{len(held) - held_out['diverged']} finite seeds, {held_out['diverged']} diverged)",
            "  per seed: " + ", ".join(f"{s}: {v:.1f}" for s, v in held_out["returns"].items()),
            f"Not the search's value: {search}.",
        ]
        candidates = held_out.get("candidates") or []
        if candidates:
            lines += [
                f"Chosen by {held_out['chosen_by']}; each candidate's held-out mean:",
                "  " + ", ".join(f"trial {c['trial']}: {_ci(c['mean'])}" for c in candidates),
                "The choice used these seeds, so this result is the best of several too (biased upwards, less than",
                "the search's value); benchmarks/experiments/check_tuned.py retrains it on fresh seeds.",
            ]
    else:
        lines = [
            "status: searched (no held-out check: --final-seeds 0); the value below is the best of a search, biased "
            "upwards:",
            f"{search}.",
        ]
    lines += [
        "Search command:",
        f"  {command}",
        "Train it with",
        f"  sb3-ddpg-ext train --env {entry.env_id} --hyperparams {BEST_FILE} --seed {FINAL_SEED_BASE}",
    ]
    header = "".join(f"# {comment_text(line)}\n" for line in lines)
    return best, header + entry.to_yaml()


@contextlib.contextmanager
def _writing(path: Path) -> Iterator[None]:
    """A file that cannot be written (a full or read-only disk) as one line naming it (the OS's error does not)."""
    try:
        yield
    except OSError as error:
        raise TuningError(f"cannot write {path}: {error.strerror or error}") from None


def _checked_entry(out: Path, text: str, env_id: str, trial: int) -> Path:
    """
    :return: a temporary file in ``out`` holding ``text`` (flushed to disk), which the package's reader accepts
    :raises TuningError: when the reader refuses it (the temporary file removed), naming the trial and the reason
    """
    with _writing(out / BEST_FILE):
        fd, name = tempfile.mkstemp(prefix=".best_hyperparams.", suffix=".yml", dir=out)  # the reader wants .yml
    tmp = Path(name)
    try:
        with _writing(out / BEST_FILE), os.fdopen(fd, "w", encoding="utf-8") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        try:
            read_hyperparams(env_id, tmp)  # what train will read
        except HyperparamsError as error:
            raise TuningError(
                f"the best entry (trial {trial}) does not read back ({comment_text(error)}); {BEST_FILE} and the "
                "other files of the folder are left as they were",
                file=out / BEST_FILE,
            ) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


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
    study: Any,
    config: ZooConfig,
    space: SearchSpace,
    output_dir: "str | os.PathLike[str]",
    settings: Any = None,
    held_out: "Mapping[str, Any] | None" = None,
) -> tuple[dict[str, Path], list[str]]:
    """
    Write the output folder's files (see the module's documentation).

    :param study: the study
    :param config: the entry the search started from
    :param space: the search space
    :param output_dir: the folder
    :param settings: the search (for the command the entry names)
    :param held_out: the best trial's final check (see :func:`best_entry`; also written as ``final_check.json``)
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
    best = best_entry(study, config, space, settings, held_out)
    # The entry is read back from its temporary file before anything is written: one the reader refuses leaves
    # the folder as it was (the previous best entry included)
    best_tmp = None if best is None else _checked_entry(out, best[1], config.env_id, best[0].number)
    try:
        if trials:
            files["csv"] = out / CSV_FILE
            with _writing(files["csv"]):
                atomic_write_text(files["csv"], study.trials_dataframe().to_csv(index=False))
        if held_out is not None:
            import json

            files["final_check"] = out / FINAL_CHECK_FILE
            with _writing(files["final_check"]):
                atomic_write_text(files["final_check"], json.dumps(dict(held_out), indent=1, allow_nan=True) + "\n")
        if best_tmp is None:
            messages.append(f"no complete trial yet: {BEST_FILE} not written")
        else:
            files["best"] = out / BEST_FILE
            with _writing(files["best"]):
                os.replace(best_tmp, files["best"])
    finally:
        if best_tmp is not None and best_tmp.exists():
            best_tmp.unlink()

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
                with _writing(out / f"{name}.png"):
                    _write_png(axes, out / f"{name}.png")
                figure = getattr(optuna.visualization, function)(study)
                with _writing(out / f"{name}.html"):
                    _write_html(figure, out / f"{name}.html")
        except TuningError:  # a file that cannot be written (a ValueError too): the command fails with it
            raise
        except (ValueError, RuntimeError, ImportError, ZeroDivisionError) as error:
            messages.append(f"{name} plot skipped: {type(error).__name__}: {error}")
            continue
        files[f"{name}.png"] = out / f"{name}.png"
        files[f"{name}.html"] = out / f"{name}.html"
    return files, messages
