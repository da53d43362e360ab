"""
Our TD3 settings against Stable-Baselines3's ``TD3``, and each command's workers on a quiet machine and beside one
busy process, side by side in one run.

1. ``--part td3``: ``sb3_ddpg_ext.DDPG`` with TD3's settings (``policy_delay=2``, ``target_policy_noise=0.2``,
   ``target_noise_clip=0.5``, ``policy_kwargs=dict(net_arch=..., n_critics=2)``) against ``stable_baselines3.TD3``
   with the same hyperparameters, timed alternately (ABBA) in pairs: env steps/s of ``learn(steps)`` and the ratio,
   one PyTorch thread (the commands' default). On a branch whose DDPG has no ``policy_delay`` it says so and skips.
2. ``--part commands``: the workers as the commands start them (:func:`sb3_ddpg_ext.distributed.run_workers`, which
   ``compare`` and ``tune`` use; ``train`` runs in its own process with the same thread rule, which the one-worker
   row is): each worker builds the model, warms up, then times ``learn(steps)``. Every configuration runs quiet and
   beside one Python busy loop (a subprocess started here, paused while quiet, killed at the end), in alternating
   order; the ratio busy / quiet is what counts (goal: at least 0.85 for one worker). SB3's TD3 with two threads
   (what ``compare --n-jobs 1`` gave its worker before) is the reference.

Example (the runs in ``docs/performance.rst``)::

    python benchmarks/perf/td3_throughput.py --part td3
    python benchmarks/perf/td3_throughput.py --part commands
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

import stable_baselines3
import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

# the script's folder is on sys.path when it runs: the helpers of its siblings
from threads import busy, start_busy_loop
from throughput import cpu_model, net_arch_spec

import sb3_ddpg_ext
from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.distributed import available_cores, run_workers

TD3_OPTIONS = dict(policy_delay=2, target_policy_noise=0.2, target_noise_clip=0.5)


def has_td3_options() -> bool:
    """Whether this branch's DDPG takes TD3's options."""
    return "policy_delay" in inspect.signature(DDPG.__init__).parameters


def make_model(kind: str, arch: list[int], settings: dict):
    """``ours-td3`` (our DDPG with TD3's settings), ``ours-ddpg`` or ``sb3-td3``, with a warm replay buffer."""
    env = make_vec_env(settings["env"], n_envs=1, seed=settings["seed"])
    kwargs = dict(
        learning_starts=settings["learning_starts"],
        batch_size=settings["batch_size"],
        seed=settings["seed"],
        device="cpu",
        verbose=0,
    )
    if kind == "sb3-td3":
        model = TD3("MlpPolicy", env, policy_kwargs=dict(net_arch=arch), **kwargs)
    elif kind == "ours-td3":
        model = DDPG("MlpPolicy", env, policy_kwargs=dict(net_arch=arch, n_critics=2), **TD3_OPTIONS, **kwargs)
    else:
        model = DDPG("MlpPolicy", env, policy_kwargs=dict(net_arch=arch), **kwargs)
    model.learn(settings["learning_starts"] + settings["warmup"])
    return model


def time_learn(model, steps: int) -> float:
    """Env steps per second of ``model.learn(steps)``, continuing the same run."""
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def bench_worker(worker: int, kind: str, arch: list[int], settings: dict, result_dir: str) -> None:
    """A worker's job (started by ``run_workers``, which set its threads): build, warm up, time, write the figure."""
    model = make_model(kind, arch, settings)
    speed = time_learn(model, settings["steps"])
    result = {"steps_per_s": speed, "threads": th.get_num_threads()}
    Path(result_dir, f"worker{worker}.json").write_text(json.dumps(result))
    model.env.close()


def run_config(kind: str, arch: list[int], n_jobs: int, threads: int, settings: dict) -> tuple[list[float], int]:
    """Each worker's env steps/s, and the threads they ran, for ``n_jobs`` workers of ``threads`` threads."""
    with tempfile.TemporaryDirectory() as result_dir:
        run_workers(
            n_jobs, bench_worker, num_threads=threads, kind=kind, arch=arch, settings=settings, result_dir=result_dir
        )
        results = [json.loads(path.read_text()) for path in sorted(Path(result_dir).glob("worker*.json"))]
    return [r["steps_per_s"] for r in results], results[0]["threads"]


def part_td3(args: argparse.Namespace, settings: dict) -> None:
    print(f"== our TD3 settings against SB3's TD3 ({cpu_model()}, 1 PyTorch thread, ABBA pairs) ==", flush=True)
    if not has_td3_options():
        print("our TD3 options are not on this branch (DDPG takes no policy_delay): nothing to compare")
        return
    th.set_num_threads(1)
    rows = []
    for spec in args.net_arch:
        arch = [int(size) for size in spec.split(",")]
        models = {kind: make_model(kind, arch, settings) for kind in ("sb3-td3", "ours-td3")}
        speeds: dict[str, list[float]] = {kind: [] for kind in models}
        for repeat in range(args.repeats):
            order = ("sb3-td3", "ours-td3") if repeat % 2 == 0 else ("ours-td3", "sb3-td3")
            for kind in order:
                speeds[kind].append(time_learn(models[kind], args.steps))
            print(
                f"[{spec}] pair {repeat + 1}: SB3 TD3 {speeds['sb3-td3'][-1]:.1f} steps/s, ours (TD3 settings) "
                f"{speeds['ours-td3'][-1]:.1f} steps/s, ratio {speeds['ours-td3'][-1] / speeds['sb3-td3'][-1]:.2f}",
                flush=True,
            )
        ratios = [o / s for o, s in zip(speeds["ours-td3"], speeds["sb3-td3"])]
        rows.append((spec, statistics.median(speeds["sb3-td3"]), statistics.median(speeds["ours-td3"]), ratios))
        for model in models.values():
            model.env.close()
    print()
    print("net_arch | SB3 TD3 steps/s | ours (TD3 settings) steps/s | ratio (median) | ratio min-max | CPU")
    for spec, sb3, ours, ratios in rows:
        print(
            f"{spec} | {sb3:.1f} | {ours:.1f} | {statistics.median(ratios):.2f} | {min(ratios):.2f}-{max(ratios):.2f}"
            f" | {cpu_model()}"
        )
    print()


def part_commands(args: argparse.Namespace, settings: dict) -> None:
    cores = available_cores()
    ours = "ours-td3" if has_td3_options() else "ours-ddpg"
    label = "ours (TD3 settings)" if has_td3_options() else "ours (DDPG; our TD3 options are not on this branch)"
    arch = [int(size) for size in args.commands_net_arch.split(",")]
    print(
        f"== the commands' workers, quiet and beside one busy loop ({cpu_model()}, {cores} core(s), "
        f"[{args.commands_net_arch}], {settings['steps']} timed steps per worker) ==",
        flush=True,
    )
    configs = {
        "one": ("train; compare/tune --n-jobs 1 (the default thread)", ours, 1, None),
        "default": (f"compare/tune default: {cores} workers, 1 thread each", ours, cores, None),
        "before": ("compare --n-jobs 1 before: 1 worker, 2 threads", ours, 1, 2),
        "sb3-1": ("SB3 TD3, 1 thread", "sb3-td3", 1, 1),
        "sb3-2": ("SB3 TD3, 2 threads", "sb3-td3", 1, 2),
    }
    loop = start_busy_loop()
    rows = []
    try:
        for name, kind, n_jobs, threads in (configs[key] for key in args.configs):
            if n_jobs > cores or (threads or 1) > cores:
                continue
            figures: dict[bool, list[float]] = {False: [], True: []}
            ran = 1
            for repeat in range(args.commands_repeats):
                for is_busy in (False, True) if repeat % 2 == 0 else (True, False):
                    busy(loop, is_busy)
                    speeds, ran = run_config(kind, arch, n_jobs, threads, settings)
                    figures[is_busy].append(statistics.mean(speeds))
                    busy(loop, False)
            quiet, loaded = statistics.median(figures[False]), statistics.median(figures[True])
            rows.append((name, kind, n_jobs, ran, quiet, loaded))
            print(
                f"{name} [{kind}]: quiet {quiet:.1f} steps/s per worker, beside a busy loop {loaded:.1f} "
                f"({loaded / quiet:.2f}x)",
                flush=True,
            )
    finally:
        loop.kill()
        loop.wait()
    print()
    print("command / workers | model | workers | threads each | quiet steps/s per worker | busy | busy / quiet | CPU")
    for name, kind, n_jobs, ran, quiet, loaded in rows:
        model = label if kind.startswith("ours") else "SB3 TD3"
        print(
            f"{name} | {model} | {n_jobs} | {ran} | {quiet:.1f} | {loaded:.1f} | {loaded / quiet:.2f} | {cpu_model()}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--part", choices=("td3", "commands", "both"), default="both")
    parser.add_argument("--net-arch", nargs="+", type=net_arch_spec, default=["256,256", "400,300"])
    parser.add_argument("--commands-net-arch", type=net_arch_spec, default="256,256")
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--steps", type=int, default=500, help="env steps timed per measurement")
    parser.add_argument("--repeats", type=int, default=4, help="pairs per net size (part td3)")
    parser.add_argument(
        "--configs", nargs="+", choices=("one", "default", "before", "sb3-1", "sb3-2"),
        default=["one", "default", "before", "sb3-1", "sb3-2"], help="the configurations of part commands",
    )  # fmt: skip
    parser.add_argument("--commands-repeats", type=int, default=2, help="quiet/busy rounds per configuration")
    parser.add_argument("--warmup", type=int, default=200, help="env steps with training before timing")
    parser.add_argument("--learning-starts", type=int, default=100)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so that the busy loop is killed on the way out
    settings = dict(
        env=args.env,
        seed=args.seed,
        learning_starts=args.learning_starts,
        batch_size=args.batch_size,
        warmup=args.warmup,
        steps=args.steps,
    )
    print(
        f"machine: {cpu_model()} ({th.backends.cpu.get_cpu_capability()}), {available_cores()} core(s) available, "
        f"torch {th.__version__}, SB3 {stable_baselines3.__version__}, sb3_ddpg_ext {sb3_ddpg_ext.__version__}; "
        f"{args.env}, batch {args.batch_size}; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}",
        flush=True,
    )
    if args.part in ("td3", "both"):
        part_td3(args, settings)
    if args.part in ("commands", "both"):
        part_commands(args, settings)
    print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
