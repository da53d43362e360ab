"""
Does a tuned entry of ``hyperparams/ddpg_ext.yml`` reproduce its held-out result when a user trains it?

The issue's test of a tuned entry (issue 19): ``sb3-ddpg-ext train --env ENV --seed S``, for seeds the search never
saw, should give what the entry claims. This script runs exactly that command line (the package's ``train`` in a
subprocess, the file's entry, one PyTorch thread) for ``--seeds`` (default 2000..2004: neither the search's seeds nor
the held-out check's 1000..1004), evaluates each run at the end on the same number of deterministic episodes as the
held-out check, and prints each seed's return, their mean and IQM with 95% stratified-bootstrap CIs, the held-out
check's, and the verdict (the exit status). The entry REPRODUCES when both hold:

- **no more failures**: a seed fails when its return is below the env's threshold (``compare``'s thresholds:
  Gymnasium's ``reward_threshold``, Pendulum-v1 -200), or, for an env without one, below the lowest held-out return
  by more than the env's margin; the failures of the new seeds and of the held-out ones are compared by Fisher's exact
  test, and more new failures with p < 0.05 break the check;
- **no lower mean**: the new mean is not below the held-out mean by more than the env's equivalence margin
  (:func:`sb3_ddpg_ext.compare.thresholds.margin_of`: 2% of the distance from a random policy's return to the
  threshold; 5% of the held-out mean's size where the env has none). One-sided: a user who gets more than the entry
  claims has not been misled. This is the rule that a collapse of some new seeds breaks even at five seeds, where
  Fisher's test cannot reject two failures of five against none (p = 0.44), and where the old rule (the difference's
  CI contains 0) could not fail on an env whose held-out returns had no spread (InvertedPendulum-v5: 1000 on every
  seed gives a degenerate interval).

The difference of the means with its CI and whether the new mean lies inside the held-out mean's CI are printed beside
the verdict, as information.

The held-out check is read from the search's ``final_check.json`` (``sb3-ddpg-ext tune`` writes it beside
``best_hyperparams.yml``)::

    python benchmarks/experiments/check_tuned.py --env Pendulum-v1 \
        --final-check benchmarks/results/tune_Pendulum-v1/final_check.json

Exit status: 0 when the entry reproduces, 1 when it does not, 2 for a bad argument, a missing or broken
``--final-check`` file or a failed run (one line).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: benchmarks/experiments/)
#: one run's line of this script's output
_RUN_LINE = re.compile(r"^seed (\d+): final return (-?\d+(?:\.\d+)?|nan|-?inf)$", re.MULTILINE)


def _fail(message: str) -> NoReturn:
    """One line on stderr and exit 2: a bad input, never a verdict."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(float(value))


def _held_out(path: Path) -> dict:
    """The stored final check (``mean``/``iqm`` as [point, low, high], ``returns``, ``n_eval_episodes``), checked."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        _fail(f"cannot read the held-out check {path}: {str(error)[:120]}")
    held = data.get("held_out", data) if isinstance(data, dict) else None
    keys = {"mean", "iqm", "returns", "n_eval_episodes", "n_timesteps"}
    if not isinstance(held, dict) or not keys <= set(held) or not isinstance(held["returns"], dict):
        _fail(f"{path} holds no held-out check ({', '.join(sorted(keys))})")
    if not held["returns"] or not all(_finite(v) for v in held["returns"].values()):
        _fail(f"{path}: the held-out returns are not finite numbers")
    for name in ("mean", "iqm"):
        value = held[name]
        if not isinstance(value, list) or len(value) != 3 or not all(_finite(v) for v in value):
            _fail(f"{path}: {name} is not [point, low, high] of finite numbers")
    for name in ("n_eval_episodes", "n_timesteps"):
        if not isinstance(held[name], int) or isinstance(held[name], bool) or held[name] < 1:
            _fail(f"{path}: {name} is not a positive integer")
    for name in ("seeds", "search_seeds"):
        seeds = held.get(name, [])
        if not isinstance(seeds, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in seeds):
            _fail(f"{path}: {name} is not a list of integer seeds")
    return held


def _ci(value: Sequence[float]) -> str:
    return f"{value[0]:.1f} [{value[1]:.1f}, {value[2]:.1f}]"


def failure_line(env_id: str | None, held_returns: Sequence[float]) -> tuple[float, str]:
    """:return: the return below which a seed counts as failed, and where it comes from"""
    from sb3_ddpg_ext.compare.thresholds import margin_of, threshold_of

    found = threshold_of(env_id) if env_id else None
    if found is not None:
        return found[0], f"the env's threshold ({found[1]})"
    margin = (margin_of(env_id) if env_id else None) or 0.05 * abs(float(np.mean(held_returns)))
    return min(held_returns) - margin, f"the lowest held-out return minus {margin:.1f}"


def verdict(returns: Sequence[float], held: dict, env_id: str | None = None) -> tuple[bool, list[str]]:
    """
    Read the new runs against the held-out check (the rule is in the module's documentation).

    :param returns: the new runs' final returns, one per seed
    :param held: the held-out check (``_held_out``)
    :param env_id: the env (its threshold and margin); None: the held-out returns alone set them
    :return: whether the entry reproduces, and the lines that say so
    """
    from rliable import metrics
    from scipy.stats import fisher_exact

    from sb3_ddpg_ext.compare.thresholds import margin_of
    from sb3_ddpg_ext.stats import DEFAULT_REPS, interval, interval_estimate

    new = np.asarray(returns, dtype=float).reshape(-1, 1)
    old = np.asarray([float(v) for v in held["returns"].values()], dtype=float).reshape(-1, 1)
    mean, iqm = interval(new, metrics.aggregate_mean), interval(new, metrics.aggregate_iqm)
    point, low, high = interval_estimate((new, old), lambda a, b: np.array([np.mean(a) - np.mean(b)]), DEFAULT_REPS, 0)
    difference = (float(point[0]), float(low[0]), float(high[0]))
    line, source = failure_line(env_id, old.ravel().tolist())
    failed_new = int(np.sum(~np.isfinite(new) | (new < line)))
    failed_old = int(np.sum(old < line))
    p = float(fisher_exact([[failed_new, len(new) - failed_new], [failed_old, len(old) - failed_old]]).pvalue)
    more_failures = failed_new / len(new) > failed_old / len(old) and p < 0.05
    margin = (margin_of(env_id) if env_id else None) or 0.05 * abs(float(np.mean(old)))
    lower = not math.isfinite(difference[0]) or difference[0] < -margin
    same = not more_failures and not lower
    inside = math.isfinite(mean[0]) and held["mean"][1] <= mean[0] <= held["mean"][2]
    lines = [
        f"train: mean {_ci(mean)}, IQM {_ci(iqm)}",
        f"held-out check, seeds {held.get('seeds')}: mean {_ci(held['mean'])}, IQM {_ci(held['iqm'])}",
        f"failures (below {line:.1f}, {source}): {failed_new}/{len(new)} against {failed_old}/{len(old)} held out "
        f"(Fisher p = {p:.2g}): " + ("MORE failures (p < 0.05)" if more_failures else "not more failures at p < 0.05"),
        f"difference of the means (train - held-out): {_ci(difference)}; margin {margin:.1f}: "
        + ("the new mean is LOWER by more than the margin" if lower else "not lower by more than the margin"),
        "verdict: the entry " + ("REPRODUCES its held-out result" if same else "does NOT reproduce"),
        f"strict reading: the train mean is {'inside' if inside else 'OUTSIDE'} the held-out mean's CI",
    ]
    return same, lines


def _say(read: tuple[bool, list[str]], heading: str) -> int:
    """Print the verdict's lines under ``heading``; :return: the exit status (0 reproduces, 1 does not)"""
    same, lines = read
    print("\n".join([heading, *lines]))
    return 0 if same else 1


def _train(env_id: str, hyperparams: Path, seed: int, n_eval_episodes: int, folder: Path) -> float:
    """One ``sb3-ddpg-ext train`` run; :return: its final evaluation's mean return (from the run's ``run.yml``)."""
    log_folder = folder / f"seed_{seed}"
    command = [
        sys.executable,
        "-m",
        "sb3_ddpg_ext.cli",
        "train",
        "--env",
        env_id,
        "--hyperparams",
        str(hyperparams),
        "--seed",
        str(seed),
        "--n-eval-episodes",
        str(n_eval_episodes),
        "--log-folder",
        str(log_folder),
        "--no-progress-bar",
    ]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no output)"])[-1][:300]
        _fail(f"seed {seed}: {' '.join(command[3:])} exited {done.returncode}: {last}")
    try:
        (run_yml,) = log_folder.glob("*/*/run.yml")
        value = yaml.safe_load(run_yml.read_text())["results"]["final_evaluation"]["mean_return"]
    except (ValueError, KeyError, TypeError, OSError, yaml.YAMLError) as error:
        _fail(f"seed {seed}: the run wrote no readable final evaluation ({type(error).__name__})")
    if not isinstance(value, (int, float)):
        _fail(f"seed {seed}: the run's final evaluation is not a number")
    return float(value)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True)
    parser.add_argument("--hyperparams", type=Path, default=ROOT / "hyperparams" / "ddpg_ext.yml")
    parser.add_argument("--final-check", type=Path, required=True, help="the search's final_check.json")
    parser.add_argument("--seeds", type=int, nargs="+", default=[2000, 2001, 2002, 2003, 2004])
    parser.add_argument("--keep", type=Path, default=None, help="keep the run folders here (default: a temp folder)")
    parser.add_argument(
        "--reread",
        type=Path,
        default=None,
        help="train nothing: read the seeds' returns from this script's earlier output (its 'seed S: final return V'"
        " lines) and give the verdict again",
    )
    args = parser.parse_args(argv)
    held = _held_out(args.final_check)
    if args.reread is not None:
        try:
            found = _RUN_LINE.findall(args.reread.read_text(encoding="utf-8"))
        except OSError as error:
            parser.error(f"cannot read {args.reread}: {error}")
        if not found:
            parser.error(f"{args.reread} has no 'seed S: final return V' line")
        args.seeds = [int(seed) for seed, _ in found]
    used = set(int(s) for s in held.get("seeds", [])) | set(int(s) for s in held.get("search_seeds", []))
    if used & set(args.seeds):
        parser.error(f"seeds {sorted(used & set(args.seeds))} were used by the search or its held-out check")
    if args.reread is not None:  # nothing trains: the entry is not read
        read = verdict([float(value) for _, value in found], held, args.env)
        return _say(read, f"seeds {args.seeds} (reread from {args.reread})")

    from sb3_ddpg_ext.config import load_hyperparams_file

    entry = load_hyperparams_file(args.hyperparams).get(args.env)
    if entry is None:
        parser.error(f"{args.hyperparams} has no {args.env} entry")
    if int(float(entry["n_timesteps"])) != int(held["n_timesteps"]):
        parser.error(f"the entry trains {entry['n_timesteps']} steps, the held-out check {held['n_timesteps']}")

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        returns = []
        for seed in args.seeds:
            value = _train(args.env, args.hyperparams, seed, int(held["n_eval_episodes"]), folder)
            print(f"seed {seed}: final return {value:.1f}", flush=True)
            returns.append(value)
    return _say(verdict(returns, held, args.env), f"seeds {args.seeds}")


if __name__ == "__main__":
    sys.exit(main())
