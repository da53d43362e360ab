"""
What a small hostile model zip costs ``DDPG.load`` (weights-only, the default) before it is refused: time and peak
memory of two files made from a tiny saved model, one asking for a replay buffer of 10^15 transitions, one with a
manifest filled up to the bound (an observation space of millions of dimensions, which the networks would need).

    python benchmarks/perf/hostile_model_files.py                 # the manifest at the bound (16 MiB)
    python benchmarks/perf/hostile_model_files.py --manifest-mib 1

Each case runs in a fresh process, so that the peak memory is its own (the baseline, torch imported and a model
loaded, is printed first).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

_CASE = """
import resource, sys, time
from sb3_ddpg_ext import DDPG
from sb3_ddpg_ext.persistence.manifest import ModelFileError
DDPG.load(sys.argv[2])  # the baseline: torch imported, a small model loaded
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
try:
    DDPG.load(sys.argv[1])
    outcome = "loaded"
except ModelFileError as error:
    outcome = "ModelFileError: " + str(error).split(": ", 1)[1][:70]
except Exception as error:
    outcome = f"{type(error).__name__} escaped: {str(error)[:60]}"
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(f"{time.perf_counter() - start:.2f} {base / 1024:.0f} {(peak - base) / 1024:.0f} {outcome}")
"""


def rewrite(source: Path, target: Path, edit) -> Path:
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for item in old.infolist():
            content = old.read(item.filename)
            if item.filename == "manifest.json":
                manifest = json.loads(content)
                edit(manifest)
                content = json.dumps(manifest, separators=(",", ":")).encode()
            new.writestr(item.filename, content)
    return target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--manifest-mib", type=float, default=16.0, help="size of the filled manifest (default 16)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="hostile_") as tmp:
        run_cases(Path(tmp), args.manifest_mib)


def run_cases(folder: Path, manifest_mib: float) -> None:
    from sb3_ddpg_ext import DDPG

    small = folder / "small.zip"
    DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]), buffer_size=1000, batch_size=32).save(small)
    n = max(int(manifest_mib * 2**20 / 4) - 10_000, 1)  # low and high: n zeros each, "0," per zero

    def big_space(manifest):
        zeros = {"dtype": "float32", "shape": [n], "data": [0] * n}
        manifest["observation_space"] = {"type": "Box", "dtype": "float32", "shape": [n], "low": zeros, "high": zeros}

    cases = {
        "buffer_size 10^15": lambda manifest: manifest["arguments"].__setitem__("buffer_size", 10**15),
        f"manifest of {manifest_mib:g} MiB (a Box of {n} dims)": big_space,
    }
    print(f"machine: {sys.platform}, Python {sys.version.split()[0]}")
    for name, edit in cases.items():
        path = rewrite(small, folder / "hostile.zip", edit)
        result = subprocess.run(
            [sys.executable, "-c", _CASE, str(path), str(small)], capture_output=True, text=True, check=True
        )
        seconds, base, extra, outcome = result.stdout.split(" ", 3)
        print(
            f"{name}: zip {path.stat().st_size / 1024:.0f} KiB, {seconds} s, +{extra} MiB over a {base} MiB "
            f"baseline: {outcome.strip()}"
        )


if __name__ == "__main__":
    main()
