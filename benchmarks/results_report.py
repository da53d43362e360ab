"""
docs/results.rst from the stored grids, not by hand.

Each grid is a folder ``benchmarks/results/<name>/`` holding the Optuna storage of a ``sb3-ddpg-ext compare`` run
(``study.db``) and the CSVs the report writes there. The study alone is enough (the run folders, ``runs/``, are not
needed and are not in the repository): this script reads the completed cells from it, rewrites the grid's report
files (``report.md``, ``runs.csv``, ``evaluations.csv``, ``summary.json``, the PNGs), copies the PNGs to
``docs/_static/results/`` and writes one reStructuredText page: per grid and env, the table of every method (final
return, area under the curve, time to the env's threshold, each as IQM with its 95% CI, the cells completed out of
those planned), the probability of improvement, the learning curves and overestimation plots, and for a grid whose
methods come in ``X-const``/``X-sched`` pairs (the noise ablation), whether the schedule helps and by how much.

Usage::

    python benchmarks/results_report.py --grid benchmarks/results/suite --grid benchmarks/results/noise_ablation \\
        --out docs/results.rst
"""

import argparse
import math
import shutil
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

HEAD = """.. _results:

Results{suffix}
=======

This page is generated from the stored grids by::

    python benchmarks/results_report.py {args}

(do not edit it by hand: rerun the command; the grids' run commands are ``benchmarks/suite.sh`` and
``benchmarks/noise_ablation.sh``, each resumable).

Every number is the interquartile mean (IQM) across seeds with its 95% stratified-bootstrap confidence interval
({reps} replications, rliable); "cells" counts the runs completed out of those planned. Final return: the last
deterministic evaluation; area under the curve: the evaluation return averaged over training; time to the threshold:
env steps and training seconds (evaluations excluded) to the first evaluation at or above the env's threshold, IQM
over the runs that reached it ("reached": how many did). P(A > B) is the probability of improvement of the final
return.
"""


def _fmt(value: float) -> str:
    if value is None or not math.isfinite(value):
        return "—"
    return f"{value:.1f}" if abs(value) >= 100 else f"{value:.2f}"


def _ci(triple: Sequence[float]) -> str:
    point, low, high = triple
    if not math.isfinite(point):
        return "—"
    return f"{_fmt(point)} [{_fmt(low)}, {_fmt(high)}]"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = [".. list-table::", "   :header-rows: 1", ""]
    for row in [header, *rows]:
        lines.append(f"   * - {row[0] or ' '}")
        lines += [f"     - {cell or ' '}" for cell in row[1:]]
    return [*lines, ""]


def _title(text: str, char: str) -> list[str]:
    return [text, char * len(text), ""]


def env_section(env_id: str, part: Mapping[str, Any]) -> list[str]:
    """:return: the rst of one env of one grid: the table and the probabilities of improvement"""
    names = part["methods"]
    rows = []
    threshold = next((part["table"][m]["threshold"] for m in names if "threshold" in part["table"][m]), None)
    header = ["method", "cells", "final return", "area under the curve"]
    if threshold is not None:
        value = f"{threshold['threshold']:g}"
        header += [f"steps to {value} (IQM)", f"train s to {value} (IQM)", "reached"]
    header.append("final Q bias Q - G (mean)")
    for method in names:
        row = part["table"][method]
        cells = [
            method,
            f"{row['cells'][0]}/{row['cells'][1]}",
            _ci(row["final_return"]["iqm"]),
            _ci(row["auc"]["iqm"]),
        ]
        if threshold is not None:
            t = row["threshold"]
            cells += [_ci(t["steps"]), _ci(t["seconds"]), f"{t['reached']}/{t['runs']}"]
        cells.append(_bias(row) or _fmt(math.nan))
        rows.append(cells)
    lines = _title(env_id, "^")
    if threshold is not None:
        lines += [f"Threshold {threshold['threshold']:g} ({threshold['source']}).", ""]
    lines += _table(header, rows)
    if len(names) > 1:
        poi = part["probability_of_improvement"]
        lines += [f"Probability of improvement of the final return on {env_id}, P(row > column) [95% CI]:", ""]
        lines += _table(["", *names], [[x, *["—" if x == y else _ci(poi[x][y]) for y in names]] for x in names])
    return lines


def _verdict(low: float, high: float, better: str, worse: str, level: str) -> str:
    """The plain reading of a probability of improvement's CI: above 0.5, below it, or containing it."""
    if low > 0.5:
        return better
    if high < 0.5:
        return worse
    return level


def _pair(env_id: str, part: Mapping[str, Any], a: str, b: str, p_name: str, verdict: str) -> str:
    """One finding: ``a`` against ``b`` on an env, their final-return IQMs, the difference and P(a > b)."""
    x, y = part["table"][a], part["table"][b]
    p = part["probability_of_improvement"][a][b]
    diff = x["final_return"]["iqm"][0] - y["final_return"]["iqm"][0]
    reached = ""
    if "threshold" in x and "threshold" in y:  # a bimodal task (solved or not) reads better as how many solved it
        tx, ty = x["threshold"], y["threshold"]
        reached = (
            f"; runs that reached {tx['threshold']:g}: {tx['reached']}/{tx['runs']} "
            f"against {ty['reached']}/{ty['runs']}"
        )
    return (
        f"* {env_id}, ``{a}`` against ``{b}``: final-return IQM {_ci(x['final_return']['iqm'])} "
        f"against {_ci(y['final_return']['iqm'])} (difference {_fmt(diff)}), {p_name} "
        f"{_ci(p)} over {x['runs']} and {y['runs']} seeds{reached}: {verdict}."
    )


def _bias(row: Mapping[str, Any]) -> "str | None":
    """A method's final critic bias Q - G as the table shows it (the mean with its CI, else the mean alone), None if
    not measured."""
    if "final_bias" in row:
        return _ci(row["final_bias"])
    if "final_bias_mean" in row:
        return _fmt(row["final_bias_mean"])
    return None


def _findings(
    summary: Mapping[str, Any],
    partner: Callable[[str], "str | None"],
    p_name: str,
    readings: Sequence[str],
    with_bias: bool = False,
) -> list[str]:
    """
    :param partner: the method a method is read against (None: it is not read against any)
    :param readings: what a CI of P above 0.5, below it, or containing it says (:func:`_verdict`)
    :param with_bias: add the final critic bias of both methods where both have one
    :return: per env, one :func:`_pair` line for each method whose partner ran there too
    """
    lines: list[str] = []
    for env_id, part in summary.items():
        names = part["methods"]
        for a in names:
            b = partner(a)
            if b is None or b not in names:
                continue
            _, low, high = part["probability_of_improvement"][a][b]
            verdict = _verdict(low, high, *readings)
            biases = _bias(part["table"][a]), _bias(part["table"][b])
            if with_bias and None not in biases:
                verdict += f"; final Q bias {biases[0]} against {biases[1]}"
            lines.append(_pair(env_id, part, a, b, p_name, verdict))
    return lines


def schedule_findings(summary: Mapping[str, Any]) -> list[str]:
    """
    :return: for methods named ``...-const`` and ``...-sched`` (one variant with constant noise, one with the
        schedule), per env: the IQM difference of the final return and P(sched > const), and plainly whether the
        schedule helps (the CI of P above 0.5), hurts (below) or makes no measurable difference
    """
    return _findings(
        summary,
        lambda m: m[: -len("-sched")] + "-const" if m.endswith("-sched") else None,
        "P(sched > const)",
        (
            "**the schedule helps**",
            "**the schedule hurts**",
            "**no measurable effect of the schedule** (the CI of P contains 0.5)",
        ),
    )


def noise_type_findings(summary: Mapping[str, Any]) -> list[str]:
    """
    :return: for methods named ``...ou-X`` and ``...gauss-X`` (the same schedule, Ornstein-Uhlenbeck against Gaussian
        noise), per env: the IQM difference of the final return and P(OU > Gaussian), read as
        :func:`schedule_findings` reads the schedule
    """
    return _findings(
        summary,
        lambda m: m.replace("ou-", "gauss-", 1) if "ou-" in m else None,
        "P(OU > Gaussian)",
        (
            "**OU noise is better**",
            "**Gaussian noise is better**",
            "**no measurable difference in the final return** (the CI of P contains 0.5)",
        ),
    )


#: Our method and the baselines it is read against, in the suite
OURS, BASELINES = "ddpg-ext", ("zoo-ddpg", "zoo-td3", "zoo-sac")


def baseline_findings(summary: Mapping[str, Any]) -> list[str]:
    """
    :return: per env where our DDPG (``ddpg-ext``) ran: against each of SB3's methods that ran there, the IQM
        difference of the final return and P(ours > SB3), and plainly whether ours is better (the CI of P above 0.5),
        worse (below) or level with it (the CI contains 0.5); an env where ours did not run is said to be missing
    """
    lines: list[str] = []
    for env_id, part in summary.items():
        names = part["methods"]
        if OURS not in names:
            lines.append(
                f"* {env_id}: ``{OURS}`` has no completed cell here yet (its cells run once its entry is tuned: "
                "``TUNED`` in ``benchmarks/suite.sh``)."
            )
            continue
        missing = [f"``{b}``" for b in BASELINES if b not in names]
        if missing:
            lines.append(f"* {env_id}: no completed cell yet of {', '.join(missing)}: no comparison yet.")
        for base in [b for b in BASELINES if b in names]:
            _, low, high = part["probability_of_improvement"][OURS][base]
            verdict = _verdict(
                low, high, "**ours is better**", "**ours is worse**", "**level** (the CI of P contains 0.5)"
            )
            lines.append(_pair(env_id, part, OURS, base, "P(ours > SB3)", verdict))
    return lines


#: The DDPG-to-TD3 ladder: its first rung (DDPG with TD3's settings) and the rungs that each add one change, or all
LADDER_BASE, LADDER_RUNGS = "ladder-ddpg", ("ladder-cdq", "ladder-delay", "ladder-smooth", "ladder-td3")


def ladder_findings(summary: Mapping[str, Any]) -> list[str]:
    """
    :return: per env where the ladder's first rung (``ladder-ddpg``) ran: each other rung that ran there against it,
        the IQM difference of the final return and P(rung > ladder-ddpg), read as :func:`schedule_findings` reads the
        schedule, with the final critic bias of both (TD3's changes are meant to lower it)
    """
    return _findings(
        summary,
        lambda m: LADDER_BASE if m in LADDER_RUNGS else None,
        f"P(rung > {LADDER_BASE})",
        (
            "**the change helps**",
            "**the change hurts**",
            "**no measurable effect** (the CI of P contains 0.5)",
        ),
        with_bias=True,
    )


def tune_section(folder: Path) -> list[str]:
    """
    :param folder: a search's output (``benchmarks/results/tune_<ENV>``, from ``benchmarks/tune_suite.sh``)
    :return: the rst of its held-out check and entry, read from the files ``sb3-ddpg-ext tune`` wrote there
    """
    import json

    check, best = folder / "final_check.json", folder / "best_hyperparams.yml"
    if not check.is_file() or not best.is_file():
        return [f"* ``{folder.as_posix()}``: the search has not finished its held-out check yet.", ""]
    held = json.loads(check.read_text(encoding="utf-8"))
    held = held.get("held_out", held)
    text = best.read_text(encoding="utf-8")
    env_id = next(line[:-1] for line in text.splitlines() if line and not line.startswith(("#", " ")))
    seeds = ", ".join(f"{s}: {_fmt(v)}" for s, v in held["returns"].items())
    trial = f"trial {held['trial']}, search value {_fmt(held['search_value'])} over seeds {held['search_seeds']}"
    if held.get("candidates"):  # tune --final-candidates: the check chose among the best trials
        others = "; ".join(f"trial {c['trial']}: {_ci(c['mean'])}" for c in held["candidates"])
        which = (
            f"Chosen by {held['chosen_by']} (held-out mean of each: {others}; the choice used these seeds, so the "
            f"chosen result is biased upwards): {trial},"
        )
    else:
        which = f"The best trial ({trial})"
    lines = _title(f"Tuned entry: {env_id}", "^")
    lines += [
        f"From ``{folder.as_posix()}/study.db`` (the search) and ``final_check.json`` (its held-out check). {which}"
        f" retrained on held-out seeds, {held['n_timesteps']} steps, final evaluation of "
        f"{held['n_eval_episodes']} deterministic episodes: mean {_ci(held['mean'])}, IQM {_ci(held['iqm'])} "
        f"(per seed: {seeds}). The entry, as written by the search (its comment holds the command):",
        "",
        ".. code-block:: yaml",
        "",
        *[f"    {line}" if line else "" for line in text.splitlines()],
        "",
    ]
    again = folder / "check_tuned.txt"  # benchmarks/check_tuned.py's output, kept beside the search
    if again.is_file():
        # its verdict lines: not the comments, the seeds' lines or the held-out check (the lines above say it)
        text = again.read_text(encoding="utf-8").splitlines()
        found = [line for line in text if line.strip() and not line.startswith(("#", "seed", "held-out check"))]
        runs = [line[len("seed ") :].replace(": final return ", ": ") for line in text if line.startswith("seed ")]
        lines += [
            f"Trained again with ``sb3-ddpg-ext train`` (``benchmarks/check_tuned.py``, ``{again.as_posix()}``): "
            + "; ".join(found + ([f"per seed: {', '.join(runs)}"] if runs else []))
            + ".",
            "",
        ]
    return lines


def grid_section(grid: Path, static: Path, docs: Path, reps: int, study_name: str) -> list[str]:
    """Rewrite a grid's report from its study and :return: its rst section"""
    from sb3_ddpg_ext.compare.grid import open_study
    from sb3_ddpg_ext.compare.report import cell_counts, write_report

    if not (grid / "study.db").is_file():
        raise SystemExit(f"error: {grid} holds no study.db (run the grid's command first)")
    study = open_study(None, grid, study_name)
    files = write_report(study, grid, reps=reps)
    import json

    summary = json.loads(files["summary"].read_text(encoding="utf-8"))
    lines = _title(f"Grid ``{grid.name}``", "-")
    # every cell the study holds, also those of envs and methods with no completed run yet (not in the tables)
    counts = cell_counts(study)
    planned = sum(pair[1] for methods in counts.values() for pair in methods.values())
    n_runs = sum(pair[0] for methods in counts.values() for pair in methods.values())
    lines += [
        f"From ``{grid.as_posix()}/study.db``: {n_runs} runs completed of {planned} planned.",
        "",
    ]
    findings = schedule_findings(summary)
    if findings:
        lines += ["**Does scheduling the noise help?**", "", *findings, ""]
    findings = noise_type_findings(summary)
    if findings:
        lines += ["**Ornstein-Uhlenbeck or Gaussian noise?**", "", *findings, ""]
    if any(base in part["methods"] for part in summary.values() for base in BASELINES):
        lines += ["**Our DDPG against SB3's methods** (the Zoo's settings):", "", *baseline_findings(summary), ""]
    findings = ladder_findings(summary)
    if findings:
        lines += [
            "**The DDPG-to-TD3 ladder**: each of TD3's changes against DDPG with TD3's settings:",
            "",
            *findings,
            "",
        ]
    static.mkdir(parents=True, exist_ok=True)
    for name in ("learning_curves", "overestimation"):
        if name in files:
            target = static / f"{grid.name}_{name}.png"
            shutil.copyfile(files[name], target)
            lines += [f".. image:: /{target.relative_to(docs).as_posix()}", f"   :alt: {name} of {grid.name}", ""]
    for env_id, part in summary.items():
        lines += env_section(env_id, part)
    return lines


def main(argv: "list[str] | None" = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", action="append", required=True, type=Path, help="a stored grid folder; repeatable")
    parser.add_argument("--out", type=Path, default=Path("docs/results.rst"), help="the page (docs/results.rst)")
    parser.add_argument("--static", type=Path, default=None, help="where the PNGs go (default: DOCS/_static/results)")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap replications (2000)")
    parser.add_argument("--study-name", default="compare", help="the grids' study name (compare)")
    parser.add_argument("--intro", type=Path, default=None, help="an rst file inserted after the head (why, budgets)")
    parser.add_argument(
        "--tune", action="append", default=[], type=Path, help="a search's output folder (tune_<ENV>); repeatable"
    )
    args = parser.parse_args(argv)
    docs = args.out.resolve().parent
    static = (args.static or docs / "_static" / "results").resolve()
    shown = " ".join(
        [
            *(f"--grid {g.as_posix()}" for g in args.grid),
            *(f"--tune {t.as_posix()}" for t in args.tune),
            *([f"--intro {args.intro.as_posix()}"] if args.intro is not None else []),
            f"--out {args.out.as_posix()}",
        ]
    )
    lines = HEAD.format(suffix="", args=shown, reps=args.reps).splitlines()
    lines[3] = "=" * len(lines[2])  # the title's underline
    if args.intro is not None:
        lines += ["", args.intro.read_text(encoding="utf-8").rstrip(), ""]
    if args.tune:
        lines += ["", *_title("Tuned entries", "-")]
        for folder in args.tune:
            lines += tune_section(folder)
    for grid in args.grid:
        lines += ["", *grid_section(grid, static, docs, args.reps, args.study_name)]
    args.out.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    print(f"wrote {args.out} ({len(args.grid)} grid(s)); plots in {static}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
