"""
Worker processes of tuning and comparison on this machine, and how many PyTorch threads each one runs.

:func:`plan_workers` chooses, :func:`run_workers` starts ``n_jobs`` processes, each setting its threads with
:func:`set_worker_threads`. The default is **one PyTorch thread per worker** and, for ``compare`` and ``tune``,
as many workers as there are cores (capped by the runs to do and by :data:`DEFAULT_MAX_JOBS`): on the 2-core EPYC
of ``docs/performance.rst`` a second thread seldom paid for DDPG's update (twice in ten settings up to [1024, 1024]),
and beside one busy process it made the update 6 to 25 times slower (``benchmarks/perf/threads.py``; a thread that waits
at a barrier for one the scheduler took off its core waits a whole time slice), while one thread per core in
separate processes never collapses. ``--num-threads`` overrides.
"""

import multiprocessing
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sb3_ddpg_ext.common.validation import check_int

__all__ = [
    "DEFAULT_MAX_JOBS",
    "MAX_JOBS_PER_CORE",
    "ONE_THREAD_REASON",
    "WorkerPlan",
    "available_cores",
    "choose_threads",
    "max_jobs",
    "plan_workers",
    "run_workers",
    "set_worker_threads",
]

#: The default ``--n-jobs`` is the cores available, at most this many
DEFAULT_MAX_JOBS = 8
#: ``--n-jobs`` above this many workers per core is refused: each worker is a Python process with PyTorch (about
#: 300 MB), and more of them than cores only share the cores out (``--n-jobs 64`` on 2 cores started 66 processes)
MAX_JOBS_PER_CORE = 2
#: What the default is and why, in terms that hold on any machine (said in the message of the choice; the
#: measurements behind it are in docs/performance.rst)
ONE_THREAD_REASON = (
    "one per process, and tune and compare run one worker process per core: the small networks of DDPG gain little "
    "from more intra-op threads, and threads beyond the free cores slow every process; see docs/performance.rst"
)


def available_cores() -> int:
    """:return: the cores this process may run on (its affinity mask where the OS has one), at least 1"""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def max_jobs(cores: int | None = None) -> int:
    """
    :param cores: cores available (default: :func:`available_cores`)
    :return: the most worker processes accepted on this machine (:data:`MAX_JOBS_PER_CORE` per core)
    """
    return MAX_JOBS_PER_CORE * (available_cores() if cores is None else cores)


@dataclass(frozen=True)
class WorkerPlan:
    """
    How many workers run here and with how many PyTorch threads each, and why.

    :param n_jobs: worker processes
    :param n_threads: PyTorch threads of each (-1: PyTorch's default, left unset)
    :param cores: cores available
    :param jobs_reason: why that many workers
    :param threads_reason: why that many threads
    """

    n_jobs: int
    n_threads: int
    cores: int
    jobs_reason: str
    threads_reason: str

    @property
    def message(self) -> str:
        """One line saying what was chosen and why."""
        threads = "PyTorch's default threads" if self.n_threads == -1 else f"{self.n_threads} PyTorch thread(s)"
        return (
            f"{self.n_jobs} worker(s) on {self.cores} core(s) ({self.jobs_reason}), {threads} each "
            f"({self.threads_reason})"
        )


def choose_threads(num_threads: int | None, n_jobs: int = 1, cores: int | None = None) -> tuple[int, str]:
    """
    :param num_threads: the threads asked for (None: the default, one; -1: PyTorch's default)
    :param n_jobs: processes that will run at once here
    :param cores: cores available (default: :func:`available_cores`)
    :return: the threads per process and why, for the message
    :raises TypeError: for a non-integer (booleans included)
    :raises ValueError: for 0, a negative value other than -1, or more threads than cores
    """
    cores = available_cores() if cores is None else cores
    if num_threads is None:
        return 1, f"the default: {ONE_THREAD_REASON}; --num-threads overrides"
    num_threads = check_int("num_threads", num_threads)
    if num_threads == -1:
        return -1, "--num-threads -1"
    if num_threads < 1:
        raise ValueError(f"num_threads must be at least 1, or -1 for PyTorch's default, got {num_threads}")
    if num_threads > cores:
        raise ValueError(f"num_threads {num_threads} is more than the {cores} core(s) available here")
    if num_threads * n_jobs > cores:
        return (
            num_threads,
            f"--num-threads {num_threads}: {num_threads * n_jobs} threads on {cores} core(s), oversubscribed",
        )
    return num_threads, f"--num-threads {num_threads}"


def plan_workers(
    n_jobs: int | None = None, num_threads: int | None = None, n_runs: int | None = None, cores: int | None = None
) -> WorkerPlan:
    """
    Choose the workers and their threads.

    :param n_jobs: worker processes asked for (None: the cores available, at most ``n_runs`` and
        :data:`DEFAULT_MAX_JOBS`)
    :param num_threads: PyTorch threads per worker asked for (None: one, see the module; -1: PyTorch's default)
    :param n_runs: runs (trials, cells) to do, the most workers that can be busy (None: unknown)
    :param cores: cores available (default: :func:`available_cores`)
    :return: the plan, with its message
    :raises TypeError: for a non-integer (booleans included)
    :raises ValueError: for a value below 1, more workers than :func:`max_jobs`, more threads than cores
    """
    cores = available_cores() if cores is None else cores
    if n_jobs is None:
        limit = min(cores, DEFAULT_MAX_JOBS)
        n_jobs = max(1, min(limit, n_runs)) if n_runs is not None else limit
        runs = f", {n_runs} run(s)" if n_runs is not None and n_runs < limit else ""
        jobs_reason = f"the default: one per core{runs}, at most {DEFAULT_MAX_JOBS}; --n-jobs overrides"
    else:
        n_jobs = check_int("n_jobs", n_jobs, minimum=1)
        if n_jobs > max_jobs(cores):
            raise ValueError(
                f"n_jobs {n_jobs} is too many for the {cores} core(s) here: at most {max_jobs(cores)} "
                f"({MAX_JOBS_PER_CORE} per core)"
            )
        jobs_reason = f"--n-jobs {n_jobs}"
    n_threads, threads_reason = choose_threads(num_threads, n_jobs, cores)
    return WorkerPlan(n_jobs, n_threads, cores, jobs_reason, threads_reason)


def set_worker_threads(n_threads: int, worker: int = 0, log: Callable[[str], None] | None = None) -> int:
    """
    Set this process's PyTorch threads, and say so.

    :param n_threads: the threads (-1: PyTorch's default, left as it is)
    :param worker: this worker's index (for the message)
    :param log: where the message goes (default: stderr)
    :return: the threads PyTorch now runs
    """
    import torch as th

    if n_threads > 0:
        th.set_num_threads(n_threads)
    message = f"worker {worker}: {th.get_num_threads()} PyTorch thread(s) (pid {os.getpid()})"
    if log is None:
        print(message, file=sys.stderr, flush=True)
    else:
        log(message)
    return int(th.get_num_threads())


def _worker_main(target: Callable[..., Any], worker: int, n_threads: int, kwargs: dict[str, Any]) -> None:
    set_worker_threads(n_threads, worker)
    target(worker=worker, **kwargs)


def run_workers(n_jobs: int, target: Callable[..., Any], num_threads: int | None = None, **kwargs: Any) -> list[int]:
    """
    Run ``target(worker=i, **kwargs)`` in ``n_jobs`` processes (in this process when ``n_jobs`` is 1, its PyTorch
    threads restored afterwards), each with ``num_threads`` PyTorch threads, and wait for them.

    :param n_jobs: number of workers, at least 1
    :param target: a module-level function (it is started with multiprocessing's ``spawn``)
    :param num_threads: PyTorch threads per worker (None: one, see :func:`plan_workers`; -1: PyTorch's default)
    :param kwargs: its keyword arguments (picklable)
    :return: the workers' exit codes (0: finished; negative: killed by that signal)
    :raises ValueError: for a bad ``n_jobs`` or ``num_threads``
    """
    n_jobs = check_int("n_jobs", n_jobs, minimum=1)
    n_threads, _ = choose_threads(num_threads, n_jobs)
    if n_jobs == 1:
        import torch as th

        threads = th.get_num_threads()
        try:
            _worker_main(target, 0, n_threads, kwargs)
        finally:  # this process's own setting is its caller's again
            th.set_num_threads(threads)
        return [0]
    # spawn, not fork: torch's thread pools and open database connections do not survive a fork
    context = multiprocessing.get_context("spawn")
    processes = [
        context.Process(target=_worker_main, args=(target, worker, n_threads, kwargs), name=f"worker-{worker}")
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
