"""Argument types shared by the commands: each refuses a bad value with argparse's one-line error (exit 2)."""

import argparse

__all__ = ["device", "n_jobs", "non_negative_int", "num_threads", "positive_int", "study_name"]


def _integer(text: str, minimum: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
    return value


def positive_int(text: str) -> int:
    """:return: an integer >= 1"""
    return _integer(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """:return: an integer >= 0"""
    return _integer(text, 0, "a non-negative integer")


def num_threads(text: str) -> int:
    """
    :return: a number of PyTorch threads per process, from 1 to the cores available here, or -1 for PyTorch's
        default (more threads than cores only wait for each other)
    """
    from sb3_ddpg_ext.distributed.workers import available_cores

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer or -1, got {text!r}") from None
    if value < 1 and value != -1:
        raise argparse.ArgumentTypeError(f"expected a positive integer or -1 (PyTorch's default), got {value}")
    cores = available_cores()
    if value > cores:
        raise argparse.ArgumentTypeError(f"{value} threads is more than the {cores} core(s) available here")
    return value


def n_jobs(text: str) -> int:
    """:return: a number of worker processes here, from 1 to :func:`sb3_ddpg_ext.distributed.workers.max_jobs`"""
    from sb3_ddpg_ext.distributed.workers import MAX_JOBS_PER_CORE, available_cores, max_jobs

    value = _integer(text, 1, "a positive integer")
    if value > max_jobs():
        raise argparse.ArgumentTypeError(
            f"{value} worker processes is too many for the {available_cores()} core(s) here: at most {max_jobs()} "
            f"({MAX_JOBS_PER_CORE} per core)"
        )
    return value


def device(text: str) -> str:
    """
    :return: a PyTorch device that exists here: ``auto``, ``cpu``, ``cuda``, ``cuda:N`` (N below the number of GPUs)
        or ``mps``; a device that does not exist is an error, never a silent fall-back to the CPU
    """
    import torch as th

    if text == "auto":
        return text
    try:
        parsed = th.device(text)
    except (RuntimeError, ValueError):
        raise argparse.ArgumentTypeError(f"unknown device {text!r}: expected auto, cpu, cuda, cuda:N or mps") from None
    if parsed.type == "cuda":
        count = th.cuda.device_count() if th.cuda.is_available() else 0
        if count == 0:
            raise argparse.ArgumentTypeError(f"device {text!r}: no CUDA GPU is available here")
        if parsed.index is not None and parsed.index >= count:
            raise argparse.ArgumentTypeError(f"device {text!r}: there are only {count} CUDA GPUs (cuda:0..{count - 1})")
    elif parsed.type == "mps":
        if not (hasattr(th.backends, "mps") and th.backends.mps.is_available()):
            raise argparse.ArgumentTypeError(f"device {text!r}: MPS is not available here")
    elif parsed.type != "cpu":
        raise argparse.ArgumentTypeError(f"unsupported device {text!r}: expected auto, cpu, cuda, cuda:N or mps")
    return text


def study_name(text: str) -> str:
    """:return: a study's name (:data:`sb3_ddpg_ext.distributed.storage.STUDY_NAME_PATTERN`: it names a folder too)"""
    from sb3_ddpg_ext.distributed import StorageError, check_study_name

    try:
        return check_study_name(text)
    except StorageError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
