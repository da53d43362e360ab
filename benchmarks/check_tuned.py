"""
Does a tuned entry of ``hyperparams/ddpg_ext.yml`` reproduce its held-out result when a user trains it?

The issue's test of a tuned entry (issue 19): ``sb3-ddpg-ext train --env ENV --seed S``, for seeds the search never
saw, should land within the held-out check's CI. This script runs exactly that command line (the package's ``train``
in a subprocess, the file's entry, one PyTorch thread) for ``--seeds`` (default 2000..2004: neither the search's
seeds nor the held-out check's 1000..1004), evaluates each run at the end on the same number of deterministic
episodes as the held-out check, and prints each seed's return, their mean and IQM with 95% stratified-bootstrap CIs
(rliable, as everywhere in the package), the held-out check's, and two readings of "reproduces":

- the verdict (the exit status): the 95% CI of the difference of the two means (train minus held-out, rliable's
  stratified bootstrap of independent samples: the two sets of seeds are different runs) contains 0, i.e. the two
  sets of seeds are not distinguishable at this many seeds;
- the strict reading, printed beside it: the new mean lies inside the held-out mean's CI. A second sample's mean
  falls outside the first's 95% CI about one time in six even when both come from the same distribution, more often
  when a task's returns are as tight as a solved MountainCar's (a spread of 0.5), so it is a line, not the verdict.

The held-out check is read from the search's ``final_check.json`` (``sb3-ddpg-ext tune`` writes it beside
``best_hyperparams.yml``)::

    python benchmarks/check_tuned.py --env Pendulum-v1 \
        --final-check benchmarks/results/tune_Pendulum-v1/final_check.json

Exit status: 0 when the difference's CI contains 0, 1 when it does not, 2 for a bad argument or a failed run.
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

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
#: one run's line of this script's output
_RUN_LINE = re.compile(r"^seed (\d+): final return (-?\d+(?:\.\d+)?|nan|-?inf)$", re.MULTILINE)


def _held_out(path: Path) -> dict:
    """The stored final check (``mean``/``iqm`` as [point, low, high], ``returns``, ``n_eval_episodes``)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise SystemExit(f"error: cannot read the held-out check {path}: {error}") from None
    held = data.get("held_out", data) if isinstance(data, dict) else None
    keys = {"mean", "iqm", "returns", "n_eval_episodes", "n_timesteps"}
    if not isinstance(held, dict) or not keys <= set(held) or not isinstance(held["returns"], dict):
        raise SystemExit(f"error: {path} holds no held-out check ({', '.join(sorted(keys))})")
    return held


def _ci(value: Sequence[float]) -> str:
    return f"{value[0]:.1f} [{value[1]:.1f}, {value[2]:.1f}]"


def verdict(returns: Sequence[float], held: dict) -> tuple[bool, list[str]]:
    """
    Read the new runs against the held-out check.

    :param returns: the new runs' final returns, one per seed
    :param held: the held-out check (``_held_out``)
    :return: whether the difference's CI contains 0, and the lines that say so
    """
    from rliable import metrics

    from sb3_ddpg_ext.compare.bootstrap import interval_estimate
    from sb3_ddpg_ext.compare.report import DEFAULT_REPS, interval

    new = np.asarray(returns, dtype=float).reshape(-1, 1)
    old = np.asarray([float(v) for v in held["returns"].values()], dtype=float).reshape(-1, 1)
    mean, iqm = interval(new, metrics.aggregate_mean), interval(new, metrics.aggregate_iqm)
    point, low, high = interval_estimate((new, old), lambda a, b: np.array([np.mean(a) - np.mean(b)]), DEFAULT_REPS, 0)
    difference = (float(point[0]), float(low[0]), float(high[0]))
    same = all(math.isfinite(v) for v in difference) and difference[1] <= 0.0 <= difference[2]
    inside = math.isfinite(mean[0]) and held["mean"][1] <= mean[0] <= held["mean"][2]
    lines = [
        f"train: mean {_ci(mean)}, IQM {_ci(iqm)}",
        f"held-out check, seeds {held.get('seeds')}: mean {_ci(held['mean'])}, IQM {_ci(held['iqm'])}",
        f"difference of the means (train - held-out): {_ci(difference)}: "
        + ("contains 0: the entry REPRODUCES its held-out result" if same else "excludes 0: it does NOT reproduce"),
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
        raise SystemExit(f"error: seed {seed}: {' '.join(command[1:])} exited {done.returncode}: {done.stderr[-2000:]}")
    (run_yml,) = log_folder.glob("*/*/run.yml")
    return float(yaml.safe_load(run_yml.read_text())["results"]["final_evaluation"]["mean_return"])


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
        read = verdict([float(value) for _, value in found], held)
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
    return _say(verdict(returns, held), f"seeds {args.seeds}")


if __name__ == "__main__":
    sys.exit(main())
