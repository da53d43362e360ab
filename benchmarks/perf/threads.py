"""
Where a second PyTorch thread pays: the DDPG update at 1 and 2 threads, on a quiet machine and beside one busy
process, side by side in one run.

For every setting (hidden sizes x batch size) the script builds our DDPG (fast path, its own one-thread rule for
small networks switched off so that "2 threads" means two) and SB3's DDPG (autograd, what the reference path and
SB3's TD3 run), fills their replay buffers, then times ``model.train(1, batch_size)`` at 1 and at 2 threads, quiet
and busy, in interleaved order (the order turns round at every repeat). "Busy" is one Python busy loop, a
subprocess the script starts itself and pauses (SIGSTOP) while it measures "quiet"; it is killed at the end.
What counts is the ratio within one run: the 2-thread time over the 1-thread time (below 1: the second thread
pays) and the busy time over the quiet time, medians over the repeats.

Example (the run in ``docs/performance.rst``, about two minutes on 2 cores)::

    python benchmarks/perf/threads.py
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import time

import stable_baselines3
import torch as th
from stable_baselines3 import DDPG as SB3DDPG
from stable_baselines3.common.env_util import make_vec_env

# the script's folder is on sys.path when it runs: the helpers of its sibling
from throughput import cpu_model, net_arch_spec, update_flops, update_products

import sb3_ddpg_ext
import sb3_ddpg_ext.fast.update as fast_update
from sb3_ddpg_ext import DDPG

#: hidden sizes x batch sizes measured by default
DEFAULT_SETTINGS = ("64,64:256", "256,256:256", "400,300:256", "256,256:1024", "1024,1024:256")


def setting_spec(spec: str) -> tuple[str, int]:
    """An argparse type: ``ARCH:BATCH`` such as ``400,300:256``."""
    arch, sep, batch = spec.partition(":")
    if not sep or not batch.isdigit() or int(batch) < 1:
        raise argparse.ArgumentTypeError(f"{spec!r} is not ARCH:BATCH such as 400,300:256")
    return net_arch_spec(arch), int(batch)


def start_busy_loop() -> subprocess.Popen:
    """
    One Python busy loop in a subprocess, paused (SIGSTOP) until :func:`busy` resumes it. It ends by itself when
    this process is gone (it loops while its parent is this one), and in a session of its own it is sent SIGHUP
    (which ends it) if this process dies while it is stopped.
    """
    code = f"import os\nwhile os.getppid() == {os.getpid()}: pass"
    process = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    os.kill(process.pid, signal.SIGSTOP)
    return process


def busy(process: subprocess.Popen, on: bool) -> None:
    """Resume (``on``) or pause the busy loop, and give the scheduler a moment."""
    os.kill(process.pid, signal.SIGCONT if on else signal.SIGSTOP)
    time.sleep(0.2)


def make_model(kind: str, env_id: str, arch: list[int], batch_size: int, seed: int):
    """Our DDPG (fast path) or SB3's, with a replay buffer of a few batches."""
    env = make_vec_env(env_id, n_envs=1, seed=seed)
    kwargs = dict(
        learning_starts=batch_size,
        batch_size=batch_size,
        policy_kwargs=dict(net_arch=arch),
        seed=seed,
        device="cpu",
        verbose=0,
    )
    model = SB3DDPG("MlpPolicy", env, **kwargs) if kind == "sb3" else DDPG("MlpPolicy", env, **kwargs)
    model.learn(batch_size + 20)
    return model


def time_update(model, threads: int, batch_size: int, seconds: float) -> float:
    """Milliseconds per ``train(1, batch_size)`` on ``threads`` threads over about ``seconds``, after a warm call."""
    th.set_num_threads(threads)
    model.train(gradient_steps=1, batch_size=batch_size)
    calls, start = 0, time.perf_counter()
    while True:
        model.train(gradient_steps=1, batch_size=batch_size)
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return elapsed / calls * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--settings", nargs="+", type=setting_spec, default=[setting_spec(s) for s in DEFAULT_SETTINGS],
        metavar="ARCH:BATCH", help=f"hidden sizes and batch size (default: {' '.join(DEFAULT_SETTINGS)})",
    )  # fmt: skip
    parser.add_argument("--impls", nargs="+", choices=("ours", "sb3"), default=["ours", "sb3"])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds per setting")
    parser.add_argument("--seconds", type=float, default=0.25, help="seconds per timing")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    # "2 threads" must mean two: the fast path's own rule would run small networks on one whatever is set
    fast_update.SINGLE_THREAD_MFLOP = 0.0
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"machine: {cpu_model()} ({th.backends.cpu.get_cpu_capability()}), {cores} core(s) available, "
        f"torch {th.__version__}, SB3 {stable_baselines3.__version__}, sb3_ddpg_ext {sb3_ddpg_ext.__version__}"
    )
    print(
        f"{args.env}, ms per train(1, batch), {args.repeats} interleaved rounds of ~{args.seconds} s timings; "
        "busy: one Python busy loop; ours: fast path with its one-thread rule off"
    )
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so that the busy loop is killed on the way out
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"load average before (1, 5, 15 min): {load} (other processes on the machine)", flush=True)
    loop = start_busy_loop()
    rows = []
    try:
        for spec, batch_size in args.settings:
            arch = [int(size) for size in spec.split(",")]
            for kind in args.impls:
                th.set_num_threads(1)
                model = make_model(kind, args.env, arch, batch_size, args.seed)
                env = model.env
                products = update_products(env.observation_space.shape[0], env.action_space.shape[0], arch, batch_size)
                mflop = update_flops(products) / 1e6
                times: dict[tuple[bool, int], list[float]] = {(b, t): [] for b in (False, True) for t in (1, 2)}
                order = [(False, 1), (False, 2), (True, 1), (True, 2)]
                for repeat in range(args.repeats):
                    for is_busy, threads in order if repeat % 2 == 0 else order[::-1]:
                        busy(loop, is_busy)
                        times[(is_busy, threads)].append(time_update(model, threads, batch_size, args.seconds))
                busy(loop, False)
                med = {key: statistics.median(values) for key, values in times.items()}
                gain_quiet = statistics.median([b / a for a, b in zip(times[(False, 1)], times[(False, 2)])])
                gain_busy = statistics.median([b / a for a, b in zip(times[(True, 1)], times[(True, 2)])])
                row = (
                    f"[{spec}] b{batch_size}",
                    kind,
                    mflop,
                    med[(False, 1)],
                    med[(False, 2)],
                    gain_quiet,
                    med[(True, 1)],
                    med[(True, 2)],
                    gain_busy,
                )
                rows.append(row)
                print(
                    f"[{spec}] batch {batch_size} {kind}: quiet 1 thread {row[3]:.2f} ms, 2 threads {row[4]:.2f} ms "
                    f"(x{gain_quiet:.2f}); busy 1 thread {row[6]:.2f} ms, 2 threads {row[7]:.2f} ms (x{gain_busy:.2f})",
                    flush=True,
                )
                env.close()
    finally:
        loop.kill()
        loop.wait()
    print()
    print(
        "setting | impl | MFLOP/update | quiet 1T ms | quiet 2T ms | 2T/1T quiet | busy 1T ms | busy 2T ms | "
        "2T/1T busy | busy 2T / quiet 1T"
    )
    for name, kind, mflop, q1, q2, gq, b1, b2, gb in rows:
        print(
            f"{name} | {kind} | {mflop:.0f} | {q1:.2f} | {q2:.2f} | {gq:.2f} | {b1:.2f} | {b2:.2f} | {gb:.2f} | "
            f"{b2 / q1:.2f}"
        )
    print(f"(CPU: {cpu_model()}; below 1 in 2T/1T: the second thread pays)")
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"load average after (1, 5, 15 min): {load}, our busy loop included")


if __name__ == "__main__":
    main()
