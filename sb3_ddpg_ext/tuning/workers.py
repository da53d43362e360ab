"""
A search's worker processes and their errors: :func:`run_as_worker` runs a worker's target so that an error of the
search becomes one line and exit status 2, :func:`worker_error_dir` holds those lines and :func:`worker_errors` reads
them back in the command. Used by the study's workers (:mod:`sb3_ddpg_ext.tuning.study`) and the held-out check's
(:mod:`sb3_ddpg_ext.tuning.final_check`), so it sits below both.
"""

import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sb3_ddpg_ext.config import HyperparamsError
from sb3_ddpg_ext.distributed import storage_failures
from sb3_ddpg_ext.tuning.settings import TuneSettings, TuningError

__all__ = ["run_as_worker", "worker_error_dir", "worker_errors"]

#: A worker's error line, in :func:`worker_error_dir`
_ERROR_FILE = "worker-{}.error"


def run_as_worker(
    target: Callable[..., Any],
    worker: int,
    settings: TuneSettings,
    in_process: bool,
    error_dir: str,
    **kwargs: Any,
) -> None:
    """
    Run ``target(settings, worker, **kwargs)`` as a worker: in a worker process, an error of the search (a bad
    entry, a storage that cannot be used or written, a file) becomes one line in ``error_dir`` (read by
    :func:`worker_errors`; on stderr if that cannot be written) and exit status 2; in this process it is raised.

    :param error_dir: the folder of :func:`worker_error_dir`
    """
    try:
        with storage_failures():
            target(settings, worker, **kwargs)
    except (HyperparamsError, OSError, RuntimeError) as error:
        if in_process:
            raise
        from sb3_ddpg_ext.common.files import atomic_write_text

        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        try:
            atomic_write_text(Path(error_dir) / _ERROR_FILE.format(worker), message)
        except OSError:  # the command's line then says "its error is above"
            print(f"worker {worker}: error: {message}", file=sys.stderr, flush=True)
        sys.exit(2)


def worker_error_dir() -> "tempfile.TemporaryDirectory[str]":
    """
    :return: a temporary folder for the workers' error lines, removed when left: outside the output folder, which may
        be on the full or read-only disk that is the error
    """
    return tempfile.TemporaryDirectory(prefix="sb3-ddpg-ext-workers-", ignore_cleanup_errors=True)


def worker_errors(error_dir: str, codes: "list[int]") -> None:
    """
    :param error_dir: the workers' :func:`worker_error_dir`
    :param codes: the workers' exit codes (:func:`sb3_ddpg_ext.distributed.run_workers`)
    :raises TuningError: with the first worker's error (its line, else its exit status), and how many more
    """
    errors = []
    for worker, code in enumerate(codes):
        error_file = Path(error_dir) / _ERROR_FILE.format(worker)
        if error_file.is_file():
            errors.append(error_file.read_text(encoding="utf-8").strip())
        elif code != 0:
            errors.append(f"worker {worker} ended with exit status {code} (its error is above)")
    if errors:
        raise TuningError(errors[0] + (f" (and {len(errors) - 1} more worker errors)" if len(errors) > 1 else ""))
