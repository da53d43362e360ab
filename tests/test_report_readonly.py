"""Reports read their storage and write nothing into it (issue 28): ``compare --report-only`` on a stored grid."""

import hashlib
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("optuna")

ROOT = Path(__file__).resolve().parent.parent
GRID = ROOT / "benchmarks" / "results" / "ladder_small"


def _compare(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sb3_ddpg_ext.cli", "compare", *args], capture_output=True, text=True, check=False
    )


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


REPORT = ["--env", "Pendulum-v1", "--presets", "ddpg-ext", "--seeds", "1", "--n-timesteps", "2000", "--eval-freq"]


def test_report_only_leaves_the_study_unchanged(tmp_path):
    out = tmp_path / "grid"
    shutil.copytree(GRID, out)
    before = _digest(out / "study.db")
    done = _compare(*REPORT, "1000", "--report-only", "--bootstrap-reps", "200", "--output", str(out))
    assert done.returncode == 0, done.stderr
    assert _digest(out / "study.db") == before
    assert "Verdicts" in (out / "report.md").read_text()


def test_report_only_refuses_another_applications_database(tmp_path):
    out = tmp_path / "grid"
    out.mkdir()
    with sqlite3.connect(out / "study.db") as db:
        db.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
    before = _digest(out / "study.db")
    done = _compare(*REPORT, "1000", "--report-only", "--output", str(out))
    assert done.returncode == 2
    assert "not an Optuna storage" in done.stderr and "Traceback" not in done.stderr
    assert _digest(out / "study.db") == before
    assert sorted(p.name for p in out.iterdir()) == ["study.db"]


def test_report_only_without_a_study_or_with_a_stray_threshold(tmp_path):
    done = _compare(*REPORT, "1000", "--report-only", "--output", str(tmp_path / "none"))
    assert done.returncode == 2 and "does not exist" in done.stderr
    assert not (tmp_path / "none").exists()
    done = _compare(*REPORT, "1000", "--threshold", "Pendulum-v0=-200", "--output", str(tmp_path / "x"))
    assert done.returncode == 2 and "--threshold names Pendulum-v0" in done.stderr
    assert not (tmp_path / "x").exists()
