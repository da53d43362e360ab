"""
Worker processes of tuning and comparison on this machine: :func:`run_workers` starts ``n_jobs`` processes, each with
its PyTorch threads set by :func:`set_worker_threads` so that workers x threads fits the cores (two threads with the
other core busy ran DDPG at 10-24 env steps/s against 86-158 on a quiet machine, so oversubscription costs far more
than it gains).
"""

import multiprocessing
import os
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["run_workers", "set_worker_threads", "threads_per_worker"]


def threads_per_worker(n_jobs: int, n_cpus: int | None = None) -> int:
    """
    :param n_jobs: worker processes on this machine
    :param n_cpus: cores available (default: those this process may run on)
    :return: PyTorch threads per worker so that workers x threads fits the cores (at least 1)
    """
    if n_cpus is None:
        n_cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, n_cpus // max(1, n_jobs))


def set_worker_threads(n_jobs: int, worker: int = 0, log: Callable[[str], None] | None = None) -> int:
    """
    Set this process's PyTorch threads for ``n_jobs`` workers on the machine, and say so.

    :param n_jobs: worker processes on this machine
    :param worker: this worker's index (for the message)
    :param log: where the message goes (default: stderr)
    :return: the threads set
    """
    import torch as th

    n_threads = threads_per_worker(n_jobs)
    th.set_num_threads(n_threads)
    cores = threads_per_worker(1)
    message = (
        f"worker {worker}: {n_jobs} worker(s) on {cores} core(s), {n_threads} PyTorch thread(s) each "
        f"(pid {os.getpid()})"
    )
    if log is None:
        print(message, file=sys.stderr, flush=True)
    else:
        log(message)
    return n_threads


def _worker_main(target: Callable[..., Any], worker: int, n_jobs: int, kwargs: dict[str, Any]) -> None:
    set_worker_threads(n_jobs, worker)
    target(worker=worker, **kwargs)


def run_workers(n_jobs: int, target: Callable[..., Any], **kwargs: Any) -> list[int]:
    """
    Run ``target(worker=i, **kwargs)`` in ``n_jobs`` processes (in this process when ``n_jobs`` is 1), each with its
    PyTorch threads set by :func:`set_worker_threads`, and wait for them.

    :param n_jobs: number of workers, at least 1
    :param target: a module-level function (it is started with multiprocessing's ``spawn``)
    :param kwargs: its keyword arguments (picklable)
    :return: the workers' exit codes (0: finished; negative: killed by that signal)
    """
    if n_jobs < 1:
        raise ValueError(f"n_jobs must be at least 1, got {n_jobs}")
    if n_jobs == 1:
        _worker_main(target, 0, 1, kwargs)
        return [0]
    # spawn, not fork: torch's thread pools and open database connections do not survive a fork
    context = multiprocessing.get_context("spawn")
    processes = [
        context.Process(target=_worker_main, args=(target, worker, n_jobs, kwargs), name=f"worker-{worker}")
        for worker in range(n_jobs)
    ]
    for process in processes:
        process.start()
    try:
        for process in processes:
            process.join()
    except KeyboardInterrupt:
        for process in processes:
            process.terminate()
        raise
    return [int(process.exitcode or 0) for process in processes]
