"""
The benchmark scripts run, on tiny settings, and print what docs/performance.rst quotes from them; ``benchmarks/`` is
sorted by job (``perf/``, ``experiments/``, ``report/``), its README names every script, the scripts import public
names only, and every path of a script that the docs and the code name exists.
"""

import ast
import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks" / "perf"
#: The job folders of benchmarks/ (results/ holds what the runs left, no script)
JOBS = ("perf", "experiments", "report")
SCRIPTS = sorted(p for job in JOBS for p in (ROOT / "benchmarks" / job).rglob("*") if p.suffix in (".py", ".sh"))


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


def test_threads_prints_one_and_two_threads_quiet_and_busy_and_kills_its_busy_loop():
    command = [
        sys.executable, str(BENCHMARKS / "threads.py"), "--settings", "8,8:16", "--impls", "ours", "--repeats", "2",
        "--seconds", "0.02",
    ]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert out.startswith("machine: ") and "core(s) available" in out
    line = re.search(
        r"^\[8,8\] batch 16 ours: quiet 1 thread ([\d.]+) ms, 2 threads ([\d.]+) ms \(x([\d.]+)\); "
        r"busy 1 thread ([\d.]+) ms, 2 threads ([\d.]+) ms \(x([\d.]+)\)$",
        out,
        re.M,
    )
    assert line and all(float(value) > 0 for value in line.groups()), out
    table = out[out.index("setting | impl") :].splitlines()
    assert table[1].startswith("[8,8] b16 | ours | ") and len(table[1].split(" | ")) == 10
    assert "(CPU: " in out
    # the busy loop it started is gone: it loops only while its parent lives, and was killed anyway
    processes = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True, check=True).stdout
    assert f"while os.getppid() == {process.pid}:" not in processes


def test_td3_throughput_compares_our_td3_settings_or_says_they_are_missing():
    command = [
        sys.executable, str(BENCHMARKS / "td3_throughput.py"), "--part", "td3", "--net-arch", "8", "--steps", "20",
        "--repeats", "2", "--warmup", "5", "--learning-starts", "20", "--batch-size", "16",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert out.startswith("machine: ")
    if "our TD3 options are not on this branch" in out:
        assert "net_arch | SB3 TD3" not in out
        return
    pairs = re.findall(
        r"^\[8\] pair \d: SB3 TD3 [\d.]+ steps/s, ours \(TD3 settings\) [\d.]+ steps/s, ratio", out, re.M
    )
    assert len(pairs) == 2
    row = out[out.index("net_arch | SB3 TD3") :].splitlines()[1].split(" | ")
    assert row[0] == "8" and float(row[3]) > 0 and row[5].strip()


@pytest.mark.slow
def test_hostile_model_files_prints_each_case_refused():
    command = [sys.executable, str(BENCHMARKS / "hostile_model_files.py"), "--manifest-mib", "0.5"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    lines = re.findall(r"^(.+): zip \d+ KiB, [\d.]+ s, \+-?\d+ MiB over a \d+ MiB baseline: (.+)$", result.stdout, re.M)
    assert [name.split(" ")[0] for name, _ in lines] == ["buffer_size", "manifest"]
    assert all(outcome.startswith("ModelFileError") for _, outcome in lines), result.stdout


def test_benchmarks_holds_its_scripts_in_job_folders_and_the_readme_names_each():
    top = ROOT / "benchmarks"
    assert sorted(p.name for p in top.iterdir() if p.suffix in (".py", ".sh")) == []  # no script outside a job
    assert {p.parent.relative_to(top).parts[0] for p in SCRIPTS} == set(JOBS)
    readme = (top / "README.md").read_text(encoding="utf-8")
    for job in JOBS:
        assert f"## {job}/" in readme
        for path in (top / job).glob("*.*"):
            assert f"`{path.name}`" in readme, f"benchmarks/README.md does not name {job}/{path.name}"


def _private_uses(path: Path) -> list[str]:
    """:return: each private module, name or attribute of the package the script uses, and each name it imports
    from a module that has ``__all__`` but does not list it"""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "sb3_ddpg_ext":
            module = node.module or ""
            public = getattr(importlib.import_module(module), "__all__", None)
            for alias in node.names:
                parts = [*module.split("."), alias.name]
                if any(part.startswith("_") for part in parts) or (public is not None and alias.name not in public):
                    found.append(f"{module}.{alias.name}")
        elif isinstance(node, ast.Import):
            found += [
                alias.name
                for alias in node.names
                if alias.name.split(".")[0] == "sb3_ddpg_ext" and any(p.startswith("_") for p in alias.name.split("."))
            ]
        elif isinstance(node, ast.Attribute) and re.match(r"_(?!_)", node.attr):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                found.append(ast.unparse(node))
    return found


@pytest.mark.parametrize("script", [p for p in SCRIPTS if p.suffix == ".py"], ids=lambda p: p.name)
def test_a_benchmark_script_uses_the_package_s_public_names_only(script):
    assert _private_uses(script) == []


@pytest.mark.parametrize("script", [p for p in SCRIPTS if p.suffix == ".sh"], ids=lambda p: p.name)
def test_a_shell_script_parses_and_goes_to_the_repository_root(script):
    subprocess.run(["sh", "-n", str(script)], check=True, timeout=30)
    text = script.read_text(encoding="utf-8")
    found = re.search(r'^cd "\$\(dirname "\$0"\)/([./]+)" \|\| exit 2$', text, re.M)
    if found is None:  # a script that runs where it is started (compare_first_report.sh: its output is relative)
        assert not re.search(r"^\s*cd ", text, re.M)
        return
    assert (script.parent / found.group(1)).resolve() == ROOT


def test_the_suite_refuses_a_bad_step_before_it_runs_anything():
    env = dict(os.environ, STEP="x", PATH="/usr/bin:/bin")  # no sb3-ddpg-ext on the PATH: nothing can start
    script = ROOT / "benchmarks" / "experiments" / "suite.sh"
    result = subprocess.run(["sh", str(script)], capture_output=True, text=True, env=env, timeout=30)
    assert result.returncode == 2 and result.stderr == "suite.sh: STEP is 1, 2, 3, 4, 5 or all\n"


#: A path of a script, a config or a page under benchmarks/ (results/ holds data, named with placeholders)
_REFERENCE = re.compile(r"benchmarks/(?!results/)[\w./-]*?\.(?:py|sh|yml|rst|md)\b")


def test_every_benchmarks_path_the_docs_and_the_code_name_exists():
    # Not CHANGELOG.md (its old entries keep the paths of their release) nor docs/results.rst, which quotes the
    # commands of the stored checks as they were run (results/tune_<ENV>/check_tuned.txt)
    texts = [
        ROOT / "README.md",
        *(p for p in (ROOT / "docs").glob("*.rst") if p.name != "results.rst"),
        *(ROOT / "sb3_ddpg_ext").rglob("*.py"),
        *(ROOT / "sb3_ddpg_ext").rglob("*.yml"),
        *(ROOT / "tests").glob("*.py"),
        ROOT / "benchmarks" / "README.md",
        *(p for job in JOBS for p in (ROOT / "benchmarks" / job).rglob("*") if p.is_file()),
    ]
    missing = {
        f"{path.relative_to(ROOT)}: {name}"
        for path in texts
        for name in _REFERENCE.findall(path.read_text(encoding="utf-8"))
        if not (ROOT / name).exists()
    }
    assert sorted(missing) == []
