"""The benchmark scripts run, on tiny settings, and print what docs/performance.rst quotes from them."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_throughput_prints_pairs_update_times_and_table():
    command = [
        sys.executable, str(BENCHMARKS / "throughput.py"), "--net-arch", "8", "8,8", "--steps", "30",
        "--repeats", "2", "--update-calls", "3", "--learning-starts", "20", "--warmup", "5", "--batch-size", "16",
        "--gemm-size", "64", "--threads", "1",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert out.startswith("machine: ") and "torch " in out and "(1 threads)" in out
    pairs = re.findall(
        r"^\[(8|8,8)\] pair \d: SB3 +[\d.]+ steps/s, ours +[\d.]+ steps/s, ratio ([\d.]+); update alone", out, re.M
    )
    assert [spec for spec, _ in pairs] == ["8", "8", "8,8", "8,8"]
    assert all(float(ratio) > 0 for _, ratio in pairs)
    assert len(re.findall(r"update alone \(median\): SB3 [\d.]+ ms, ours [\d.]+ ms, ratio [\d.]+", out)) == 2
    ceilings = re.findall(
        r"^\[(8|8,8)\] the update's (\d+) matmuls alone: ([\d.]+) ms \([\d.]+ GFLOP/s\); with our rest of an env "
        r"step, at most ([\d.]+)x SB3",
        out,
        re.M,
    )
    # with L layers per net: 2L products for the target, 3L - 1 for the critic's step, 5L - 1 for the actor's
    assert [(spec, int(count)) for spec, count, _, _ in ceilings] == [("8", 18), ("8,8", 28)]
    assert all(float(ms) > 0 and float(ceiling) > 0 for _, _, ms, ceiling in ceilings)
    table = out[out.index("net_arch | SB3 steps/s") :].splitlines()
    assert [row.split(" | ")[0] for row in table[1:]] == ["8", "8,8"]
    assert all(len(row.split(" | ")) == 9 for row in table)


def test_throughput_rejects_a_bad_net_arch():
    command = [sys.executable, str(BENCHMARKS / "throughput.py"), "--net-arch", "64,x", "--steps", "10"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode != 0
    assert "64,x" in result.stderr


@pytest.mark.slow
def test_hostile_model_files_prints_each_case_refused():
    command = [sys.executable, str(BENCHMARKS / "hostile_model_files.py"), "--manifest-mib", "0.5"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    lines = re.findall(r"^(.+): zip \d+ KiB, [\d.]+ s, \+-?\d+ MiB over a \d+ MiB baseline: (.+)$", result.stdout, re.M)
    assert [name.split(" ")[0] for name, _ in lines] == ["buffer_size", "manifest"]
    assert all(outcome.startswith("ModelFileError") for _, outcome in lines), result.stdout
