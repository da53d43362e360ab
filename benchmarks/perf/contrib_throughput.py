"""
Env steps per second of the methods a comparison would run, measured before a grid is planned: sb3-contrib's TQC
and CrossQ (the ``tqc`` and ``crossq`` presets, ``zoo-tqc`` and ``zoo-crossq``) on Pendulum-v1 and
MountainCarContinuous-v0, and the goal-conditioned row (our DDPG with HER from ``hyperparams/ddpg_ext.yml``,
``zoo-tqc``, ``zoo-sac``) on FetchReach-v4 and FetchPush-v4.

Each (method, env) is resolved and built as ``compare`` builds its cells (:func:`sb3_ddpg_ext.compare.methods.
resolve_method`, :func:`sb3_ddpg_ext.run.build.build_run`), on one PyTorch thread (the commands' default); it
trains through ``learning_starts`` and ``--warmup`` steps, then ``learn(--steps)`` is timed: env steps per second
of training after learning has started, without evaluations. The replay buffer is cut to the steps the measurement
takes (``buffer_size``: a million slots of HER's buffer cost seconds to allocate and change nothing of a step's cost
this early); every other key is the method's own. A method the Zoo has no entry for (``zoo-sac`` on FetchPush-v4) is
listed as refused, with the reason.

The CPU model and the load average (other processes beside the measurement: on the shared developer machines there
are always some) are printed with the table.

Example (the runs of docs/compare.rst)::

    python benchmarks/perf/contrib_throughput.py --steps 1000
    python benchmarks/perf/contrib_throughput.py --envs Pendulum-v1 --methods crossq --steps 300
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import torch as th

# the script's folder is on sys.path when it runs: the helper of a sibling
from throughput import cpu_model

from sb3_ddpg_ext.compare.methods import resolve_method
from sb3_ddpg_ext.config import HyperparamsError
from sb3_ddpg_ext.run.build import build_run

#: The methods measured on each env by default.
DEFAULT_GRID: dict[str, tuple[str, ...]] = {
    "Pendulum-v1": ("tqc", "crossq", "zoo-tqc", "zoo-crossq"),
    "MountainCarContinuous-v0": ("tqc", "crossq", "zoo-tqc", "zoo-crossq"),
    "FetchReach-v4": ("ddpg-ext", "zoo-tqc", "zoo-sac"),
    "FetchPush-v4": ("ddpg-ext", "zoo-tqc", "zoo-sac"),
}


def describe(config: Any) -> str:
    """The settings that decide a step's cost: networks, batch, updates per step, HER."""
    kwargs = config.model_kwargs
    policy_kwargs = kwargs.get("policy_kwargs") or {}
    arch = policy_kwargs.get("net_arch", "default")
    critics = policy_kwargs.get("n_critics")
    buffer = kwargs.get("replay_buffer_class")
    parts = [
        f"net {arch}" + ("" if critics is None else f" x{critics} critics"),
        f"batch {kwargs.get('batch_size', 'default')}",
        f"train_freq {kwargs.get('train_freq', 1)}/gradient_steps {kwargs.get('gradient_steps', 1)}",
    ]
    if buffer is not None:
        parts.append(buffer.__name__)
    return ", ".join(parts)


def measure(method: str, env_id: str, steps: int, warmup: int, seed: int, overrides: dict[str, Any]) -> dict:
    """One (method, env): its entry, the steps before timing, and the timed env steps per second."""
    probe = resolve_method(method, env_id)
    starts = int(probe.model_kwargs.get("learning_starts", 100))
    total = starts + warmup + steps
    changes = {"buffer_size": total + 1, **overrides}
    config = resolve_method(method, env_id, n_timesteps=total, overrides=changes)
    run = build_run(config, seed=seed, with_eval_env=False, verbose=0, device="cpu")
    try:
        run.model.learn(starts + warmup)
        start = time.perf_counter()
        run.model.learn(steps, reset_num_timesteps=False)
        seconds = time.perf_counter() - start
    finally:
        run.close()
    return {
        "algorithm": config.algo_class.__name__,
        "entry": f"{os.path.basename(str(config.file))} ({config.entry})",
        "settings": describe(config),
        "before": starts + warmup,
        "steps_per_s": steps / seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_GRID), help="envs (default: the four of the row)")
    parser.add_argument("--methods", nargs="+", default=None, help="methods on every env (default: DEFAULT_GRID's)")
    parser.add_argument("--steps", type=int, default=1000, help="env steps timed after learning starts (1000)")
    parser.add_argument("--warmup", type=int, default=100, help="env steps with updates before timing (100)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--override", action="append", default=[], metavar="KEY=VALUE",
        help="replace a key of every entry (file form), e.g. 'policy_kwargs=dict(net_arch=[8])' (the script's test)",
    )  # fmt: skip
    args = parser.parse_args()
    if args.steps < 1 or args.warmup < 0:
        parser.error("--steps must be at least 1 and --warmup at least 0")
    import yaml

    overrides = {}
    for text in args.override:
        key, sep, value = text.partition("=")
        if not sep:
            parser.error(f"--override: expected KEY=VALUE, got {text!r}")
        overrides[key] = yaml.safe_load(value)
    th.set_num_threads(1)
    load_before = os.getloadavg()
    print(
        f"== env steps/s after learning starts ({cpu_model()}, 1 PyTorch thread, {args.steps} timed steps after "
        f"learning_starts + {args.warmup}; load average before {load_before[0]:.2f}) ==",
        flush=True,
    )
    rows = []
    for env_id in args.envs:
        for method in args.methods or DEFAULT_GRID.get(env_id, ("tqc", "crossq", "zoo-tqc", "zoo-crossq")):
            try:
                row = measure(method, env_id, args.steps, args.warmup, args.seed, overrides)
            except HyperparamsError as error:
                rows.append((env_id, method, None, f"refused: {error}"))
                print(f"{method} on {env_id}: refused: {error}", flush=True)
                continue
            rows.append((env_id, method, row, ""))
            print(f"{method} on {env_id}: {row['steps_per_s']:.1f} env steps/s ({row['settings']})", flush=True)
    load_after = os.getloadavg()
    print()
    print("env | method | algorithm | entry | settings | env steps/s")
    print("---|---|---|---|---|---:")
    for env_id, method, row, note in rows:
        if row is None:
            print(f"{env_id} | {method} | | | {note} | —")
        else:
            print(
                f"{env_id} | {method} | {row['algorithm']} | {row['entry']} | {row['settings']} | "
                f"{row['steps_per_s']:.1f}"
            )
    print()
    print(
        f"CPU: {cpu_model()}; {os.cpu_count()} logical CPU(s); load average (1 min) {load_before[0]:.2f} before, "
        f"{load_after[0]:.2f} after: other processes ran beside the measurement"
    )


if __name__ == "__main__":
    main()
