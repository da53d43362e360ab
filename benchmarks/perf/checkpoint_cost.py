"""
What a checkpoint costs: size on disk and time to write and to load, with a full replay buffer of 1M transitions on a
MuJoCo task (HalfCheetah-v5 by default), with and without the buffer.

    python benchmarks/perf/checkpoint_cost.py [--env HalfCheetah-v5] [--buffer-size 1000000] [--net-arch 400,300]

The buffer is filled with random transitions (its content does not change the cost: SB3 pickles its arrays whole),
so the script takes seconds, not the hours of collecting a million steps.
"""

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from throughput import cpu_model  # benchmarks/perf/throughput.py, beside this script

from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.persistence.checkpoint import load_checkpoint, save_checkpoint


def folder_size(path: Path) -> int:
    return sum(file.stat().st_size for file in path.rglob("*") if file.is_file())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--env", default="HalfCheetah-v5")
    parser.add_argument("--buffer-size", type=int, default=1_000_000)
    parser.add_argument("--net-arch", default="400,300")
    args = parser.parse_args()
    net_arch = [int(n) for n in args.net_arch.split(",")]

    env = make_vec_env(args.env, n_envs=1, seed=0)
    model = DDPG("MlpPolicy", env, buffer_size=args.buffer_size, policy_kwargs=dict(net_arch=net_arch), seed=0)
    model.learn(200)  # optimisers with state, a last observation
    buffer = model.replay_buffer
    assert buffer is not None
    rng = np.random.default_rng(0)
    for name in ("observations", "next_observations", "actions", "rewards"):
        array = getattr(buffer, name)
        if array is not None:
            array[...] = rng.standard_normal(array.shape).astype(array.dtype)
    buffer.pos, buffer.full = 0, True
    print(f"machine: {cpu_model()}; {args.env}, replay buffer of {args.buffer_size:,} transitions, net {net_arch}")

    directory = Path(tempfile.mkdtemp(prefix="checkpoint_cost_"))
    try:
        for include in (True, False):
            start = time.perf_counter()
            path = save_checkpoint(model, directory / ("with" if include else "without"), include_replay_buffer=include)
            write_s = time.perf_counter() - start
            size = folder_size(path)
            start = time.perf_counter()
            load_checkpoint(path, DDPG, make_vec_env(args.env, n_envs=1, seed=0), device="cpu")
            load_s = time.perf_counter() - start
            label = "with the replay buffer   " if include else "without the replay buffer"
            print(f"{label}: {size / 2**20:8.1f} MiB, write {write_s:6.2f} s, load {load_s:6.2f} s")
    finally:
        shutil.rmtree(directory, ignore_errors=True)


if __name__ == "__main__":
    main()
