"""
Training throughput of ``sb3_ddpg_ext.DDPG`` against Stable-Baselines3's ``DDPG``, at the same settings.

The two are timed alternately (ABBA order) on the same machine in one run, so that the load of a shared machine hits
both alike; what counts is the ratio within each pair and its median, not the absolute numbers. Each model is
built and warmed up once, then each measurement times ``model.learn(steps, reset_num_timesteps=False)``.

It also reports the arithmetic bound: the matmul FLOPs of one DDPG update (forward and backward of actor and
critic, the target networks' forward) over the machine's matmul rate measured in the same run (float32 GEMM of
size ``--gemm-size``), and which fraction of that bound each implementation reaches. With ``--update-calls`` it
times the update's matrix products alone as well, at their shapes and with warm operands (narrow products are bound by
writing their output, not by FLOPs), and the ratio to SB3 an update that did nothing else would reach with our rest
of an env step: the ceiling for any implementation built on these matmuls.

Example (the run in ``docs/performance.rst``)::

    python benchmarks/perf/throughput.py --net-arch 64,64 256,256 400,300 --steps 1000 --repeats 5
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import statistics
import time

import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3 import DDPG as SB3DDPG
from stable_baselines3.common.env_util import make_vec_env

import sb3_ddpg_ext
from sb3_ddpg_ext import DDPG


def layer_shapes(in_dim: int, arch: list[int], out_dim: int) -> list[tuple[int, int]]:
    """(fan_in, fan_out) of each linear layer of an MLP."""
    sizes = [in_dim, *arch, out_dim]
    return list(itertools.pairwise(sizes))


def update_products(obs_dim: int, action_dim: int, arch: list[int], batch_size: int) -> list[tuple[int, int, int]]:
    """
    The matrix products ``(m, k, n)`` of one DDPG gradient step with MLP actor and critic of hidden sizes ``arch``
    (action at the critic's input, as SB3 does), in the order the update runs them: what any implementation of the
    update has to compute.

    :param obs_dim: observation size
    :param action_dim: action size
    :param arch: hidden layer sizes of actor and critic
    :param batch_size: minibatch size
    :return: one ``(m, k, n)`` per product of an ``(m, k)`` and a ``(k, n)`` matrix
    """
    actor = layer_shapes(obs_dim, arch, action_dim)
    critic = layer_shapes(obs_dim + action_dim, arch, 1)
    b = batch_size

    def forward(shapes: list[tuple[int, int]]) -> list[tuple[int, int, int]]:
        return [(b, i, o) for i, o in shapes]

    def weight_grads(shapes: list[tuple[int, int]]) -> list[tuple[int, int, int]]:
        return [(o, b, i) for i, o in reversed(shapes)]

    def input_grads(shapes: list[tuple[int, int]]) -> list[tuple[int, int, int]]:
        return [(b, o, i) for i, o in reversed(shapes)]

    target = forward(actor) + forward(critic)  # mu'(s') and Q'(s', a')
    # Q(s, a), its weight gradients, and the input gradients of every layer but the first
    critic_step = forward(critic) + weight_grads(critic) + input_grads(critic[1:])
    # mu(s), Q(s, mu(s)), dQ/da back through the critic (to the action columns of its first layer only),
    # then the actor's weight gradients and the input gradients above its first layer
    actor_step = forward(actor) + forward(critic) + input_grads(critic[1:]) + [(b, critic[0][1], action_dim)]
    actor_step += weight_grads(actor) + input_grads(actor[1:])
    return target + critic_step + actor_step


def update_flops(products: list[tuple[int, int, int]]) -> float:
    """Matmul FLOPs of one DDPG gradient step made of ``products`` (from :func:`update_products`; a multiply-add
    counts 2)."""
    return sum(2.0 * m * k * n for m, k, n in products)


def matmuls_alone_ms(products: list[tuple[int, int, int]], calls: int) -> float:
    """
    Milliseconds per update for the update's matrix products and nothing else, at their shapes and in their order.

    Operands and outputs are allocated once per shape and reused, so they stay in cache, and the products are timed
    on one thread and on the current thread count, the faster counting (small products run faster on one): this is
    the least time these products take on this machine, a tighter bound than the FLOP count over the rate of one
    large GEMM (narrow products such as a first layer's, with 3 inputs, are bound by writing their output, not by
    FLOPs).

    :param products: the ``(m, k, n)`` of each product, from :func:`update_products`
    :param calls: updates' worth of products per timing (the best of 5 timings counts)
    :return: milliseconds per update
    """
    operands: dict[tuple[int, int], th.Tensor] = {}

    def matrix(rows: int, cols: int) -> th.Tensor:
        return operands.setdefault((rows, cols), th.randn(rows, cols))

    triples = [(matrix(m, k), matrix(k, n), th.empty(m, n)) for m, k, n in products]
    threads = th.get_num_threads()
    best = float("inf")
    try:
        for count in sorted({1, threads}):
            th.set_num_threads(count)
            for a, b, out in triples:
                th.mm(a, b, out=out)
            for _ in range(5):
                start = time.perf_counter()
                for _ in range(calls):
                    for a, b, out in triples:
                        th.mm(a, b, out=out)
                best = min(best, (time.perf_counter() - start) / calls)
    finally:
        th.set_num_threads(threads)
    return best * 1e3


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def gemm_rate(size: int, repeats: int = 5) -> float:
    """Best float32 matmul rate in FLOP/s over ``repeats`` timings of a ``size`` cube GEMM."""
    a, b = th.randn(size, size), th.randn(size, size)
    out = th.empty(size, size)
    th.mm(a, b, out=out)
    calls = max(1, int(2e9 / (2.0 * size**3)))  # about 2 GFLOP per timing
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            th.mm(a, b, out=out)
        best = min(best, (time.perf_counter() - start) / calls)
    return 2.0 * size**3 / best


def net_arch_spec(spec: str) -> str:
    """An argparse type: ``spec`` if it is comma-separated positive layer sizes (``"400,300"``)."""
    sizes = spec.split(",")
    if not all(size.isdigit() and int(size) > 0 for size in sizes):
        raise argparse.ArgumentTypeError(f"{spec!r} is not comma-separated positive layer sizes such as 400,300")
    return spec


def make_model(kind: str, args: argparse.Namespace, arch: list[int]):
    """SB3's DDPG or ours, with the same hyperparameters and a warm replay buffer."""
    env = make_vec_env(args.env, n_envs=args.n_envs, seed=args.seed)
    kwargs = dict(
        learning_starts=args.learning_starts,
        batch_size=args.batch_size,
        train_freq=args.train_freq,
        gradient_steps=args.gradient_steps,
        policy_kwargs=dict(net_arch=arch),
        seed=args.seed,
        device=args.device,
        verbose=0,
    )
    if kind == "sb3":
        model = SB3DDPG("MlpPolicy", env, **kwargs)
    else:
        model = DDPG("MlpPolicy", env, train_impl=kind, **kwargs)
    model.learn(args.learning_starts + args.warmup)
    return model


def time_learn(model, steps: int) -> float:
    """Env steps per second of ``model.learn(steps)`` (continuing the same run)."""
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def rest_of_step_ms(model, steps: int) -> float:
    """
    Milliseconds per env step of ``model.learn(steps)`` with its updates off (``gradient_steps=0``: acting, the env,
    the replay buffer, SB3's loop), timed directly. (It used to be the time of a step minus the update's time
    measured apart, a difference of two noisy timings that went below zero when the machine's load moved between
    them, and with it the ceiling, which the line printing it then did not show as a number.)
    """
    gradient_steps = model.gradient_steps
    model.gradient_steps = 0
    try:
        return 1e3 / time_learn(model, steps)
    finally:
        model.gradient_steps = gradient_steps


def time_updates(model, calls: int, batch_size: int) -> float:
    """Milliseconds per ``model.train(1, batch_size)`` call, timed over ``calls`` calls outside ``learn()``."""
    start = time.perf_counter()
    for _ in range(calls):
        model.train(gradient_steps=1, batch_size=batch_size)
    return (time.perf_counter() - start) / calls * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--net-arch", nargs="+", type=net_arch_spec, default=["64,64", "256,256", "400,300"], help="hidden sizes"
    )
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--steps", type=int, default=1000, help="env steps timed per measurement")
    parser.add_argument("--repeats", type=int, default=5, help="measurement pairs per net size")
    parser.add_argument("--warmup", type=int, default=200, help="env steps with training before timing")
    parser.add_argument("--learning-starts", type=int, default=100)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--train-freq", type=int, default=1)
    parser.add_argument("--gradient-steps", type=int, default=1)
    parser.add_argument("--n-envs", type=int, default=1)
    parser.add_argument("--impl", default="fast", choices=["fast", "reference"], help="our train_impl")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    parser.add_argument("--gemm-size", type=int, default=1024, help="size of the GEMM timing the matmul rate")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--update-calls", type=int, default=100, help="train(1, batch) calls timed per pair, the update alone (0: off)"
    )
    args = parser.parse_args()
    if args.threads is not None:
        th.set_num_threads(args.threads)

    print(
        f"machine: {cpu_model()} ({th.backends.cpu.get_cpu_capability()}), {os.cpu_count()} CPU cores, "
        f"torch {th.__version__} ({th.get_num_threads()} threads), SB3 {stable_baselines3.__version__}, "
        f"sb3_ddpg_ext {sb3_ddpg_ext.__version__}, numpy {np.__version__}"
    )
    print(
        f"{args.env}, batch {args.batch_size}, train_freq {args.train_freq}, gradient_steps {args.gradient_steps}, "
        f"{args.n_envs} env(s), {args.steps} steps per measurement, {args.repeats} pairs, ours: train_impl={args.impl}"
    )
    updates_per_step = args.gradient_steps / (args.train_freq * args.n_envs)
    rows = []
    for spec in args.net_arch:
        arch = [int(size) for size in spec.split(",")]
        models = {"sb3": make_model("sb3", args, arch), "ours": make_model(args.impl, args, arch)}
        env = models["sb3"].env
        obs_dim, action_dim = int(np.prod(env.observation_space.shape)), int(np.prod(env.action_space.shape))
        products = update_products(obs_dim, action_dim, arch, args.batch_size)
        flops = update_flops(products)
        speeds: dict[str, list[float]] = {"sb3": [], "ours": []}
        update_ms: dict[str, list[float]] = {"sb3": [], "ours": []}
        rest_ms: dict[str, list[float]] = {"sb3": [], "ours": []}
        rates = []
        for repeat in range(args.repeats):
            order = ("sb3", "ours") if repeat % 2 == 0 else ("ours", "sb3")
            for kind in order:
                speeds[kind].append(time_learn(models[kind], args.steps))
                if args.update_calls > 0:
                    update_ms[kind].append(time_updates(models[kind], args.update_calls, args.batch_size))
                    rest_ms[kind].append(rest_of_step_ms(models[kind], max(1, args.steps // 4)))
            rates.append(gemm_rate(args.gemm_size, repeats=2))
            ratio = speeds["ours"][-1] / speeds["sb3"][-1]
            alone = ""
            if args.update_calls > 0:
                alone = (
                    f"; update alone: SB3 {update_ms['sb3'][-1]:.2f} ms, ours {update_ms['ours'][-1]:.2f} ms, "
                    f"ratio {update_ms['sb3'][-1] / update_ms['ours'][-1]:.2f}"
                )
            print(
                f"[{spec}] pair {repeat + 1}: SB3 {speeds['sb3'][-1]:7.1f} steps/s, ours {speeds['ours'][-1]:7.1f} "
                f"steps/s, ratio {ratio:.2f}{alone}",
                flush=True,
            )
        if args.update_calls > 0:
            med = {kind: statistics.median(update_ms[kind]) for kind in update_ms}
            # what an env step costs besides its share of updates: acting, the env, the buffer, SB3's loop
            rest = {kind: statistics.median(rest_ms[kind]) for kind in rest_ms}
            update_ratio = statistics.median([s / o for s, o in zip(update_ms["sb3"], update_ms["ours"])])
            print(
                f"[{spec}] update alone (median): SB3 {med['sb3']:.2f} ms, ours {med['ours']:.2f} ms, ratio "
                f"{update_ratio:.2f}; the rest of an env step: SB3 {rest['sb3']:.2f} ms, ours {rest['ours']:.2f} ms",
                flush=True,
            )
            # The ceiling: an update that did nothing but its matmuls (at their best), with our rest of a step
            alone_ms = matmuls_alone_ms(products, args.update_calls)
            ceiling = 1e3 / statistics.median(speeds["sb3"]) / (alone_ms * updates_per_step + rest["ours"])
            print(
                f"[{spec}] the update's {len(products)} matmuls alone: {alone_ms:.2f} ms "
                f"({flops / alone_ms / 1e6:.1f} GFLOP/s); with our rest of an env step, at most {ceiling:.2f}x SB3",
                flush=True,
            )
        rate = max(rates)
        bound = rate / (flops * updates_per_step)  # env steps/s if only the matmuls of the updates took time
        ratios = [o / s for o, s in zip(speeds["ours"], speeds["sb3"])]
        rows.append(
            (
                spec,
                statistics.median(speeds["sb3"]),
                statistics.median(speeds["ours"]),
                statistics.median(ratios),
                min(ratios),
                max(ratios),
                flops / 1e6,
                rate / 1e9,
                statistics.median(speeds["sb3"]) / bound,
                statistics.median(speeds["ours"]) / bound,
            )
        )
        for model in models.values():
            model.env.close()

    print()
    header = (
        "net_arch",
        "SB3 steps/s",
        "ours steps/s",
        "ratio (median)",
        "ratio min-max",
        "MFLOP/update",
        "GEMM GFLOP/s",
        "SB3 bound frac",
        "ours bound frac",
    )
    print(" | ".join(header))
    for spec, sb3, ours, ratio, low, high, mflop, gflops, frac_sb3, frac_ours in rows:
        print(
            f"{spec} | {sb3:.1f} | {ours:.1f} | {ratio:.2f} | {low:.2f}-{high:.2f} | {mflop:.1f} | {gflops:.1f} | "
            f"{frac_sb3:.1%} | {frac_ours:.1%}"
        )


if __name__ == "__main__":
    main()
