"""
Issue 19's machinery: seeds per trial and the held-out final check of ``tune``, the default space fitted to the
budget, the README's tune and compare examples, the report's time to a threshold and cell counts, method variants,
``--save-models``, and docs/results.rst regenerated from a stored grid alone (``benchmarks/report/results_report.py``).
"""

import importlib.util
import json
import math
import re
import shlex
import shutil
from pathlib import Path

import optuna
import pytest
import yaml

from sb3_ddpg_ext.cli import main
from sb3_ddpg_ext.compare.thresholds import threshold_of, time_to_threshold
from sb3_ddpg_ext.distributed import open_database
from sb3_ddpg_ext.tuning import TuneSettings, TuningError, default_space, tune
from sb3_ddpg_ext.tuning.space import fit_to_budget

REPO = Path(__file__).resolve().parent.parent
TINY_SPACE = "net_arch: {choices: [[16]]}\nlearning_starts: {choices: [100]}\nbatch_size: {choices: [32, 64]}\n"
TINY_ENTRY = (
    "Pendulum-v1:\n  n_timesteps: 1000\n  policy: 'MlpPolicy'\n  learning_starts: 50\n  batch_size: 16\n"
    "  buffer_size: 2000\n  noise_type: 'normal'\n  noise_std: 0.1\n  policy_kwargs: 'dict(net_arch=[8, 8])'\n"
)
VARIANTS = "ou-const:\n  noise_type: 'ornstein-uhlenbeck'\n  noise_schedule: null\nou-sched:\n  noise_type: " \
    "'ornstein-uhlenbeck'\n  noise_schedule: 'lin_1_0.1'\n"  # fmt: skip


def _results_report():
    spec = importlib.util.spec_from_file_location("results_report", REPO / "benchmarks/report/results_report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _tiny_settings(tmp_path: Path, out: str, **changes) -> TuneSettings:
    """A 300-step search of TINY_SPACE on Pendulum-v1 into ``tmp_path / out``, two held-out seeds."""
    space = tmp_path / "space.yml"
    space.write_text(TINY_SPACE)
    fixed = dict(
        n_timesteps=300, space=str(space), output_dir=str(tmp_path / out), sampler="random", pruner="none",
        eval_freq=150, n_eval_episodes=1, device="cpu", final_seeds=2,
    )  # fmt: skip
    return TuneSettings("Pendulum-v1", **{**fixed, **changes})


# ----------------------------------------------------------------------------------------------------------------
# tune: seeds per trial, final check, fitted space
# ----------------------------------------------------------------------------------------------------------------


def test_trials_aggregate_their_seeds_and_the_entry_records_the_held_out_check(tmp_path):
    settings = _tiny_settings(tmp_path, "out", n_trials=2, seed=3, seeds_per_trial=2)
    result = tune(settings, progress=False)
    study = optuna.load_study(study_name=settings.name, storage=open_database(None, settings.output_dir))
    for trial in study.trials:
        assert trial.user_attrs["seeds"] == [3, 4]
        returns = trial.user_attrs["seed_returns"]
        assert set(returns) == {"3", "4"} and trial.value == pytest.approx(sum(returns.values()) / 2)
    held = result.held_out
    assert held is not None and held["seeds"] == [1000, 1001] and held["trial"] == result.best_number
    assert held["mean"][0] == pytest.approx(sum(held["returns"].values()) / 2)
    assert held["mean"][1] <= held["mean"][0] <= held["mean"][2]
    text = (tmp_path / "out" / "best_hyperparams.yml").read_text()
    assert "# status: tuned. Held-out check: retrained on seeds 1000..1001" in text
    assert f"mean return {held['mean'][0]:.2f}" in text and "--seeds-per-trial 2" in text and "--seed 3" in text
    assert json.loads((tmp_path / "out" / "final_check.json").read_text())["returns"] == held["returns"]
    assert yaml.safe_load(text)["Pendulum-v1"]["n_timesteps"] == 300  # the entry itself reads back
    # Rerun: the count is made and the check stored, nothing trains again
    again = tune(settings, progress=False, export=False)
    assert again.held_out == held and len(study.trials) == 2


def test_final_candidates_check_the_runners_up_and_write_the_best_held_out_entry(tmp_path, capsys):
    settings = _tiny_settings(tmp_path, "out", n_trials=3, seeds_per_trial=1, final_candidates=2)
    result = tune(settings, progress=False)
    study = optuna.load_study(study_name=settings.name, storage=open_database(None, settings.output_dir))
    ranked = sorted((t for t in study.trials if t.value is not None), key=lambda t: (-t.value, t.number))[:2]
    for trial in ranked:  # both candidates were retrained on both held-out seeds, the third trial was not
        assert all(f"final_check:{trial.number}:{seed}" in study.user_attrs for seed in (1000, 1001))
    assert sum(key.startswith("final_check:") for key in study.user_attrs) == 4
    held = result.held_out
    candidates = held["candidates"]
    assert [c["trial"] for c in candidates] == [t.number for t in ranked]
    assert held["trial"] == max(candidates, key=lambda c: c["mean"][0])["trial"] == result.best_number
    assert result.best_value == pytest.approx(next(t.value for t in ranked if t.number == held["trial"]))
    text = (tmp_path / "out" / "best_hyperparams.yml").read_text()
    assert "# Chosen by the held-out mean among the 2 best trials" in text and "--final-candidates 2" in text
    ranked_first = held["trial"] == ranked[0].number
    assert ("the best of 3 complete" if ranked_first else "the 2nd best of 3 complete") in text
    chosen = next(t for t in ranked if t.number == held["trial"])
    entry = yaml.safe_load(text)["Pendulum-v1"]
    numbers = {k: v for k, v in chosen.params.items() if isinstance(v, (int, float)) and k in entry}
    assert "batch_size" in numbers and numbers == pytest.approx({k: entry[k] for k in numbers})  # the chosen one's
    assert json.loads((tmp_path / "out" / "final_check.json").read_text())["candidates"] == json.loads(
        json.dumps(candidates)
    )


def test_the_choice_among_candidates_puts_diverged_seeds_first_then_the_held_out_aggregate():
    from sb3_ddpg_ext.tuning.final_check import choose

    def result(trial, returns, diverged=0, mean=None):
        point = sum(returns) / len(returns) if mean is None else mean
        return {"trial": trial, "search_value": 10.0 - trial, "returns": returns, "diverged": diverged,
                "mean": [point, point, point], "iqm": [point, point, point]}  # fmt: skip

    settings = TuneSettings("Pendulum-v1", n_trials=3, n_timesteps=300, final_candidates=3)
    only = result(0, [1.0])
    assert choose([only], settings) is only  # one candidate: the result as it was, no choice recorded
    picked = choose([result(0, [5.0, 5.0], diverged=1), result(1, [1.0, 2.0]), result(2, [3.0, 3.0])], settings)
    assert picked["trial"] == 2 and [c["trial"] for c in picked["candidates"]] == [0, 1, 2]
    nan = float("nan")
    assert choose([result(0, [nan], mean=nan), result(1, [-5.0])], settings)["trial"] == 1
    assert choose([result(0, [1.0]), None], settings) is None  # a candidate's check is not finished


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"final_candidates": 0}, "final_candidates"),
        ({"final_candidates": 2, "final_seeds": 0}, "--final-seeds 0 runs none"),
    ],
)
def test_bad_final_candidates_are_refused_before_a_trial(tmp_path, changes, message):
    with pytest.raises(TuningError, match=message):
        tune(_tiny_settings(tmp_path, "out", n_trials=1, **changes), progress=False)
    assert not (tmp_path / "out" / "study.db").exists()


def test_without_a_final_check_the_entry_says_searched(tmp_path):
    space = tmp_path / "space.yml"
    space.write_text(TINY_SPACE)
    args = [
        "tune", "--env", "Pendulum-v1", "--n-trials", "1", "--n-timesteps", "300", "--space", str(space),
        "--eval-freq", "150", "--n-eval-episodes", "1", "--pruner", "none", "--device", "cpu", "--no-progress-bar",
        "--seeds-per-trial", "1", "--final-seeds", "0", "--output", str(tmp_path / "out"),
    ]  # fmt: skip
    assert main(args) == 0
    text = (tmp_path / "out" / "best_hyperparams.yml").read_text()
    assert "# status: searched (no held-out check" in text and "status: tuned" not in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seeds-per-trial", "0"], "expected a positive integer"),
        (["--trial-aggregate", "median"], "invalid choice"),
        (["--seed", "999"], "reach the final check's held-out seeds"),
        (["--final-candidates", "0"], "expected a positive integer"),
        (["--final-candidates", "2", "--final-seeds", "0"], "--final-seeds 0 runs none"),
    ],
)
def test_bad_seed_options_exit_2_with_one_line(tmp_path, capsys, extra, message):
    args = ["tune", "--env", "Pendulum-v1", "--n-trials", "1", "--n-timesteps", "300", "--output", str(tmp_path)]
    try:
        code = main([*args, *extra])
    except SystemExit as exit_:  # argparse's refusals
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]
    assert not (tmp_path / "study.db").exists()


def test_the_default_space_fits_the_budget_and_says_so():
    space, notes = fit_to_budget(default_space(), 10_000, 2_000)
    assert space["learning_starts"].choices == (100, 1000)
    assert space["buffer_size"].choices == (10_000,)
    assert len(notes) == 2 and all("fitted to --n-timesteps 10000" in n for n in notes)
    same, none = fit_to_budget(default_space(), 2_000_000, 400_000)
    assert none == [] and same == default_space()
    tiny, _ = fit_to_budget(default_space(), 300, 60)
    assert tiny["learning_starts"].choices == (30,)
    lines = []
    TuneSettings("Pendulum-v1", n_trials=20, n_timesteps=10_000).resolve(log=lines.append)
    assert [line.split(":")[1].split()[0] for line in lines] == ["buffer_size", "learning_starts"]
    with pytest.raises(TuningError, match="does not reach past learning_starts 10000"):
        TuneSettings("Pendulum-v1", n_trials=20, n_timesteps=10_000, fit_space=False).resolve()


def _readme_command(word: str) -> list[str]:
    """The README's first ``sb3-ddpg-ext WORD`` example, continuation lines joined, comment dropped."""
    text = (REPO / "README.md").read_text()
    match = re.search(rf"^sb3-ddpg-ext {word} (?:.*\\\n)*.*$", text, flags=re.MULTILINE)
    assert match, f"no {word} example in README.md"
    command = match.group(0).replace("\\\n", " ")
    return shlex.split(command.split("#")[0])[1:]


def _shrink(args: list[str], **values: str) -> list[str]:
    out = list(args)
    for flag, value in values.items():
        name = "--" + flag.replace("_", "-")
        if name in out:
            out[out.index(name) + 1] = value
        else:
            out += [name, value]
    return out


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_the_readmes_tune_and_compare_examples_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    tune_args = _readme_command("tune")
    assert _shrink(tune_args) == tune_args and "--n-timesteps" in tune_args
    # The example's own budget is accepted (the space fits itself to it), then run at a few hundred steps
    steps = tune_args[tune_args.index("--n-timesteps") + 1]
    TuneSettings("Pendulum-v1", n_trials=1, n_timesteps=int(steps)).resolve()
    small = _shrink(
        tune_args, n_trials="1", n_timesteps="300", eval_freq="300", n_eval_episodes="1", seeds_per_trial="1",
        final_seeds="1", device="cpu",
    )  # fmt: skip
    assert main([*small, "--no-progress-bar"]) == 0
    assert "fitted to --n-timesteps 300" in capsys.readouterr().err
    assert "status: tuned" in (tmp_path / "tuning" / "best_hyperparams.yml").read_text()
    compare_args = _readme_command("compare")
    small = _shrink(compare_args, seeds="1", n_timesteps="300", eval_freq="300", n_eval_episodes="1")
    small += ["--override", "learning_starts=100", "--override", "policy_kwargs=dict(net_arch=[16])",
              "--override", "batch_size=16", "--override", "buffer_size=1000", "--bootstrap-reps", "100",
              "--no-progress"]  # fmt: skip
    assert main(small) == 0
    assert (tmp_path / "report" / "report.md").is_file()


# ----------------------------------------------------------------------------------------------------------------
# compare: thresholds, variants, saved models, and the results page from a stored grid
# ----------------------------------------------------------------------------------------------------------------


def test_thresholds_come_from_gymnasium_the_table_or_the_command():
    assert threshold_of("MountainCarContinuous-v0") == (90.0, "gymnasium reward_threshold")
    assert threshold_of("Pendulum-v1")[0] == -200.0
    assert threshold_of("Pendulum-v1", {"Pendulum-v1": -500})[0] == -500.0
    evaluations = [
        {"step": 100, "mean_return": -900.0, "train_wall_time": 1.0},
        {"step": 200, "mean_return": -150.0, "train_wall_time": 2.5},
        {"step": 300, "mean_return": -100.0, "train_wall_time": 4.0},
    ]
    assert time_to_threshold(evaluations, -200.0) == (200.0, 2.5)
    assert time_to_threshold(evaluations, 0.0) is None


@pytest.mark.parametrize(
    ("presets", "variants", "message"),
    [
        ("ddpg-ext@nope", True, "unknown variant 'nope'"),
        ("ddpg-ext@ou-sched", False, "give --variants FILE"),
        ("nothing@ou-sched", True, "unknown preset(s) nothing@ou-sched"),
    ],
)
def test_bad_variants_exit_2_with_one_line(tmp_path, capsys, presets, variants, message):
    entry, variants_file = tmp_path / "tiny.yml", tmp_path / "variants.yml"
    entry.write_text(TINY_ENTRY)
    variants_file.write_text(VARIANTS)
    args = ["compare", "--env", "Pendulum-v1", "--presets", presets, "--hyperparams", str(entry), "--seeds", "1",
            "--n-timesteps", "200", "--eval-freq", "100", "--output", str(tmp_path / "out")]  # fmt: skip
    if variants:
        args += ["--variants", str(variants_file)]
    try:
        code = main(args)
    except SystemExit as exit_:
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]
    assert not (tmp_path / "out" / "runs").exists()


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_results_page_is_regenerated_from_the_stored_grid_alone(tmp_path):
    entry, variants = tmp_path / "tiny.yml", tmp_path / "variants.yml"
    entry.write_text(TINY_ENTRY)
    variants.write_text(VARIANTS)
    grid = tmp_path / "results" / "ablation"

    def compare(seeds: int, *extra: str) -> int:
        return main([
            "compare", "--env", "Pendulum-v1", "--presets", "ddpg-ext@ou-const,ddpg-ext@ou-sched",
            "--hyperparams", str(entry), "--variants", str(variants), "--seeds", str(seeds), "--n-timesteps", "300",
            "--eval-freq", "150", "--n-eval-episodes", "1", "--bootstrap-reps", "100", "--output", str(grid),
            "--no-progress", "--threshold", "Pendulum-v1=-5000", *extra,
        ])  # fmt: skip

    assert compare(2, "--save-models") == 0
    model = grid / "runs" / "ddpg-ext@ou-sched" / "Pendulum-v1_seed1" / "model.zip"
    assert model.is_file()
    from sb3_ddpg_ext.persistence.manifest import has_manifest

    assert has_manifest(model)
    hyperparams = yaml.safe_load((model.parent / "hyperparams.yml").read_text())["Pendulum-v1"]
    assert hyperparams["noise_type"] == "ornstein-uhlenbeck" and hyperparams["noise_schedule"] == "lin_1_0.1"
    evaluations = json.loads((model.parent / "evaluations.json").read_text())
    assert [e["step"] for e in evaluations] == [150, 300]
    assert 0 < evaluations[0]["train_wall_time"] < evaluations[1]["train_wall_time"]
    report = (grid / "report.md").read_text()
    assert "steps to -5000 IQM" in report and "| 2/2 |" in report  # every return reaches -5000: 2 of 2 runs
    # A third seed planned but not run: the page counts 2 of 3 cells
    assert compare(3, "--n-jobs", "1", "--report-only") == 0
    from sb3_ddpg_ext.compare import build_grid
    from sb3_ddpg_ext.compare.grid import open_study, plan_grid

    cells = build_grid(
        ["Pendulum-v1"], ["ddpg-ext@ou-const", "ddpg-ext@ou-sched"], 3, 300, 150, 1, hyperparams=entry,
        variants=variants,
    )  # fmt: skip
    plan_grid(open_study(None, grid), cells)

    shutil.rmtree(grid / "runs")  # what a fresh clone has: the study and its CSVs
    docs = tmp_path / "docs"
    docs.mkdir()
    out = docs / "results.rst"
    assert _results_report().main(["--grid", str(grid), "--out", str(out), "--reps", "100"]) == 0
    rst = out.read_text()
    assert ".. list-table::" in rst and "Pendulum-v1\n^^^^" in rst
    assert "2 runs completed" not in rst and "4 runs completed of 6 planned" in rst
    assert rst.count("2/3") == 2  # cells per method
    assert "steps to -200" in rst and "solved at the end" in rst  # the default threshold (no --threshold here)
    assert "Does scheduling the noise help?" in rst and "python benchmarks/report/results_report.py --grid" in rst
    assert rst.count("python benchmarks/report/results_report.py --grid") == 1  # the command once
    assert re.search(r"``ddpg-ext@ou-sched`` against ``ddpg-ext@ou-const``: solved at the end 0/2 against 0/2", rst)
    assert "Final score per seed on Pendulum-v1" in rst and "This page states" in rst
    assert "level" not in rst.lower()
    for name in ("learning_curves", "overestimation"):
        png = docs / "_static" / "results" / f"ablation_{name}.png"
        assert png.read_bytes()[:4] == b"\x89PNG" and f"/_static/results/ablation_{name}.png" in rst


def _records(method: str, env_id: str, finals: "list[float]", first: float = -1000.0) -> list:
    """Runs of one method, seed i ending at finals[i] (three evaluations at the end, one before)"""
    from sb3_ddpg_ext.compare.report import RunRecord

    runs = []
    for seed, value in enumerate(finals):
        curve = [first, value, value, value]
        evaluations = [{"step": 1000 * (i + 1), "mean_return": v, "bias": math.nan, "train_wall_time": i + 1.0}
                       for i, v in enumerate(curve)]  # fmt: skip
        results = {"final_return": value, "wall_time": 1.0, "steps_per_s": 1.0, "train_time": 4.0, "n_timesteps": 4000}
        runs.append(RunRecord(method, env_id, seed, seed, results, evaluations))
    return runs


def _page_of(summary: dict, grid: str = "suite") -> str:
    report = _results_report()
    family = report.Family()
    text = "\n".join(report.summary_section(family, grid, summary))
    return text


def test_the_page_says_where_ours_wins_loses_or_cannot_tell():
    from sb3_ddpg_ext.compare.report import summarise

    base = [-190.0 + 8.0 * i for i in range(10)]  # the seed decides most of the return, as on Pendulum-v1
    runs = (
        _records("ddpg-ext", "Pendulum-v1", [b + 30.0 + (i % 3) for i, b in enumerate(base)])
        + _records("zoo-ddpg", "Pendulum-v1", base)  # ours is better on every seed
        + _records("zoo-sac", "Pendulum-v1", [b + 60.0 + (i % 2) for i, b in enumerate(base)])  # ours is worse
        + _records("zoo-td3", "Pendulum-v1", [b + 30.0 + 25.0 * (-1) ** i for i, b in enumerate(base)])
    )
    summary = summarise(runs, ["ddpg-ext", "zoo-ddpg", "zoo-td3", "zoo-sac"], reps=200)
    report = _results_report()
    family = report.Family()
    part = summary["Pendulum-v1"]
    ddpg = report.verdict_sentence(family, "suite", "Pendulum-v1", part, "ddpg-ext", "zoo-ddpg")
    sac = report.verdict_sentence(family, "suite", "Pendulum-v1", part, "ddpg-ext", "zoo-sac")
    td3 = report.verdict_sentence(family, "suite", "Pendulum-v1", part, "ddpg-ext", "zoo-td3")
    assert re.search(r"final score difference 3\d\.\d+ .*paired by seed.*\*\*better\*\*", ddpg)
    assert re.search(r"final score difference -2\d\.\d+ .*\*\*worse\*\*", sac)  # read back from (zoo-sac, ours)
    assert "final score" in td3 and "**inconclusive with 10 seeds" in td3
    assert "solved at the end 10/10 against 10/10" in ddpg  # -200: every run of ours ends above it
    table = _page_of(summary)
    assert "**better**" in table and "**worse**" in table and "level" not in (ddpg + sac + td3 + table).lower()


def test_the_page_reads_each_rung_of_the_ladder_against_ddpg_with_td3s_settings():
    from sb3_ddpg_ext.compare.report import summarise

    base = [-300.0 + 40.0 * i for i in range(6)]
    runs = (
        _records("ladder-ddpg", "Pendulum-v1", base)
        + _records("ladder-cdq", "Pendulum-v1", [b + 50.0 + i for i, b in enumerate(base)])
        + _records("ladder-td3", "Pendulum-v1", [b - 50.0 - i for i, b in enumerate(base)])
        + _records("zoo-td3", "Pendulum-v1", base)
        + _records("ladder-cdq", "InvertedPendulum-v5", [1000.0] * 6)
    )
    summary = summarise(runs, ["ladder-ddpg", "ladder-cdq", "ladder-td3", "zoo-td3"], reps=200)
    report = _results_report()
    lines = report.findings(
        report.Family(), "suite", summary, lambda m: "ladder-ddpg" if m in report.LADDER_RUNGS else None
    )
    assert len(lines) == 2  # one per rung beside ladder-ddpg; none where ladder-ddpg did not run; zoo-td3 is no rung
    cdq, td3 = lines
    assert "``ladder-cdq`` against ``ladder-ddpg``" in cdq and re.search(r"final score .*\*\*better\*\*", cdq)
    assert re.search(r"final score .*\*\*worse\*\*", td3)


@pytest.mark.slow
def test_the_page_shows_a_searchs_held_out_check_and_entry(tmp_path):
    report = _results_report()
    assert "has not finished its held-out check" in "\n".join(report.tune_section(tmp_path / "nothing"))
    settings = _tiny_settings(tmp_path, "tune", n_trials=1, seed=5, seeds_per_trial=1)
    held = tune(settings, progress=False).held_out
    text = "\n".join(report.tune_section(tmp_path / "tune"))
    assert "Tuned entry: Pendulum-v1\n^^^^" in text and ".. code-block:: yaml" in text
    assert f"mean {report._ci(held['mean'])}" in text and "search value" in text and "[5]" in text
    assert "    # status: tuned. Held-out check" in text and "    Pendulum-v1:" in text
    assert "Trained again" not in text
    (tmp_path / "tune" / "check_tuned.txt").write_text(
        "# cmd\nseed 2000: final return -1.0\nseeds [2000]\ntrain: mean -1.0 [-1.0, -1.0]\n"
        "held-out check, seeds [1]: x\n"
        "difference of the means (train - held-out): 0.0 [0.0, 0.0]: contains 0: the entry REPRODUCES it\n"
    )
    text = "\n".join(report.tune_section(tmp_path / "tune"))
    assert "Trained again with ``sb3-ddpg-ext train``" in text and ".. code-block:: text" in text
    assert "    seed 2000: final return -1.0" in text and "    contains 0: the entry REPRODUCES it" not in text
    assert "    difference of the means (train - held-out): 0.0 [0.0, 0.0]: contains 0" in text  # as written
    check = tmp_path / "tune" / "final_check.json"
    chosen = dict(held, candidates=[dict(held, trial=7, mean=[-9.0, -9.5, -8.5]), held], chosen_by="the held-out mean")
    check.write_text(json.dumps(chosen))
    text = "\n".join(report.tune_section(tmp_path / "tune"))
    assert "The best trial" not in text and "Chosen by ``the held-out mean`` (held-out mean of each: trial 7: " in text
    assert f"trial {held['trial']}: {report._ci(held['mean'])}; the choice used these seeds" in text


def _check_tuned():
    spec = importlib.util.spec_from_file_location("check_tuned", REPO / "benchmarks" / "experiments" / "check_tuned.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _final_check(path: Path, low: float, high: float, returns: tuple[float, ...] = (-1.0, -1.0)) -> Path:
    held = {
        "trial": 0, "seeds": [1000 + i for i in range(len(returns))], "search_seeds": [0],
        "returns": {str(1000 + i): r for i, r in enumerate(returns)}, "mean": [0.5 * (low + high), low, high],
        "iqm": [0.5 * (low + high), low, high], "n_timesteps": 300, "n_eval_episodes": 1,
    }  # fmt: skip
    path.write_text(json.dumps(held))
    return path


def test_check_tuned_refuses_seeds_the_search_used_and_a_budget_that_differs(tmp_path, capsys):
    entry = tmp_path / "tiny.yml"
    entry.write_text(TINY_ENTRY.replace("n_timesteps: 1000", "n_timesteps: 300"))
    check = _final_check(tmp_path / "final_check.json", -1e9, 1e9)
    script = _check_tuned()
    for seeds, message in ((["1001"], "were used by the search"), (["0"], "were used by the search")):
        with pytest.raises(SystemExit) as exit_:
            script.main(
                ["--env", "Pendulum-v1", "--hyperparams", str(entry), "--final-check", str(check), "--seeds", *seeds]
            )
        assert exit_.value.code == 2 and message in capsys.readouterr().err
    entry.write_text(TINY_ENTRY)  # 1000 steps: not the check's 300
    with pytest.raises(SystemExit) as exit_:
        script.main(["--env", "Pendulum-v1", "--hyperparams", str(entry), "--final-check", str(check)])
    assert exit_.value.code == 2 and "the held-out check 300" in capsys.readouterr().err
    for text, message in (
        ("{}", "holds no held-out check"),
        ("{bad", "cannot read the held-out check"),
        (
            json.dumps(
                {"mean": [1, 2, "x"], "iqm": [1, 1, 1], "returns": {"1": 1.0}, "n_eval_episodes": 1, "n_timesteps": 3}
            ),
            "mean is not [point, low, high]",
        ),
    ):
        with pytest.raises(SystemExit) as exit_:  # a bad file is exit 2, never the verdict's 1
            script.main(["--env", "Pendulum-v1", "--final-check", str(_write(tmp_path / "x.json", text))])
        assert exit_.value.code == 2 and message in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        script.main(["--env", "Pendulum-v1", "--final-check", str(tmp_path / "absent.json")])
    assert exit_.value.code == 2


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.slow
def test_check_tuned_trains_with_the_train_command_and_reads_its_ci(tmp_path, capsys):
    entry = tmp_path / "tiny.yml"
    entry.write_text(TINY_ENTRY.replace("n_timesteps: 1000", "n_timesteps: 300"))
    script = _check_tuned()
    args = ["--env", "Pendulum-v1", "--hyperparams", str(entry), "--seeds", "2000", "--keep", str(tmp_path / "a")]
    far = _final_check(tmp_path / "far.json", -1e9, 1e9, returns=(1e6, 1e6))  # wide CI, far returns
    assert script.main([*args, "--final-check", str(far)]) == 1
    out = capsys.readouterr().out
    assert "seed 2000: final return" in out and "does NOT reproduce" in out and "inside the held-out mean's CI" in out
    assert list((tmp_path / "a" / "seed_2000").glob("*/*/model.zip"))  # a real train run folder
    # the same run read again against a held-out check whose returns are the run's own: it reproduces them
    (value,) = [float(line.split()[-1]) for line in out.splitlines() if line.startswith("seed 2000: final return")]
    same = _final_check(tmp_path / "same.json", 1e8, 1e9, returns=(value, value))
    log = _write(tmp_path / "check_tuned.txt", out)
    reread = ["--env", "Pendulum-v1", "--hyperparams", str(entry), "--final-check", str(same), "--reread", str(log)]
    assert script.main(reread) == 0
    out = capsys.readouterr().out
    assert "REPRODUCES" in out and "OUTSIDE the held-out mean's CI" in out and "reread from" in out


def test_check_tuned_verdict_fails_when_seeds_collapse_and_reread_trains_nothing(tmp_path, capsys):
    script = _check_tuned()
    # MountainCar's stored check: its mean 93.5 lies 0.2 above the held-out CI: the entry reproduces it
    held = json.loads((REPO / "benchmarks/results/tune_MountainCarContinuous-v0/final_check.json").read_text())
    same, lines = script.verdict([94.0, 93.2, 93.0, 93.0, 94.1], held, "MountainCarContinuous-v0")
    assert same and "REPRODUCES" in lines[4] and "OUTSIDE" in lines[5]
    same, lines = script.verdict([-99.9, 93.2, -99.9, 93.0, -99.9], held, "MountainCarContinuous-v0")
    assert not same and "does NOT reproduce" in lines[4] and "LOWER by more than the margin" in lines[3]
    # InvertedPendulum's held-out check has no spread (1000 on every seed): two collapsed seeds of five break it,
    # though Fisher's test cannot reject 2/5 against 0/5 and the old rule (the CI of the difference contains 0) held
    ip = json.loads((REPO / "benchmarks/results/tune_InvertedPendulum-v5/final_check.json").read_text())
    same, lines = script.verdict([1000.0, 1000.0, 1000.0, 50.0, 50.0], ip, "InvertedPendulum-v5")
    assert not same and "not more failures" in lines[2] and "LOWER by more than the margin" in lines[3]
    same, _ = script.verdict([1000.0] * 5, ip, "InvertedPendulum-v5")
    assert same
    check = _final_check(tmp_path / "c.json", -2.0, 0.0, returns=(-1.0, -1.1, -0.9))
    base = ["--env", "Pendulum-v1", "--hyperparams", str(tmp_path / "missing.yml"), "--final-check", str(check)]
    log = _write(tmp_path / "log.txt", "# cmd\nseed 2000: final return -1.0\nseed 2001: final return -0.95\n")
    assert script.main([*base, "--reread", str(log)]) == 0  # no entry read, nothing trained
    assert "seeds [2000, 2001] (reread from" in capsys.readouterr().out
    for text, message in (("nothing here\n", "has no 'seed S: final return V' line"), (None, "cannot read")):
        path = _write(tmp_path / "bad.txt", text) if text else tmp_path / "absent.txt"
        with pytest.raises(SystemExit) as exit_:
            script.main([*base, "--reread", str(path)])
        assert exit_.value.code == 2 and message in capsys.readouterr().err
    log = _write(tmp_path / "used.txt", "seed 1001: final return -1.0\n")  # a held-out seed
    with pytest.raises(SystemExit) as exit_:
        script.main([*base, "--reread", str(log)])
    assert exit_.value.code == 2 and "were used by the search" in capsys.readouterr().err


def test_a_command_naming_part_of_a_stored_grid_runs_only_its_cells(tmp_path):
    entry, variants = tmp_path / "tiny.yml", tmp_path / "variants.yml"
    entry.write_text(TINY_ENTRY)
    variants.write_text(VARIANTS)
    grid = tmp_path / "grid"
    from sb3_ddpg_ext.compare import build_grid
    from sb3_ddpg_ext.compare.grid import cell_state, cell_trials, open_study, plan_grid

    both = ["ddpg-ext@ou-const", "ddpg-ext@ou-sched"]
    cells = build_grid(["Pendulum-v1"], both, 1, 300, 150, 1, hyperparams=entry, variants=variants)
    plan_grid(open_study(None, grid), cells)  # the whole grid planned (a command stopped before any run)
    args = [
        "compare", "--env", "Pendulum-v1", "--presets", "ddpg-ext@ou-sched", "--hyperparams", str(entry),
        "--variants", str(variants), "--seeds", "1", "--n-timesteps", "300", "--eval-freq", "150",
        "--n-eval-episodes", "1", "--bootstrap-reps", "100", "--n-jobs", "1", "--output", str(grid), "--no-progress",
    ]  # fmt: skip
    assert main(args) == 0
    states = {key: cell_state(trials) for key, trials in cell_trials(open_study(None, grid)).items()}
    assert states == {"ddpg-ext@ou-sched|Pendulum-v1|0": "done", "ddpg-ext@ou-const|Pendulum-v1|0": "waiting"}


def test_the_page_reads_ou_against_gaussian_noise_by_how_often_it_solves_the_task():
    from sb3_ddpg_ext.compare.report import summarise

    mc = "MountainCarContinuous-v0"
    runs = (
        _records("x@gauss-const", mc, [-0.05] * 10, first=-5.0)
        + _records("x@ou-const", mc, [93.0] * 6 + [-1.4] * 4, first=-5.0)
        + _records("x@ou-sched", mc, [93.0] * 3 + [-1.4] * 7, first=-5.0)
    )
    summary = summarise(runs, ["x@gauss-const", "x@ou-const", "x@ou-sched"], reps=200)
    report = _results_report()
    (line,) = report.findings(report.Family(), "g", summary, report._noise_partner)  # no gauss-sched beside ou-sched
    assert "``x@ou-const`` against ``x@gauss-const``: solved at the end 6/10 against 0/10" in line
    assert "difference 0.60 [0.20, 0.83], Fisher p = 0.011): **better**" in line
    (line,) = report.findings(report.Family(), "g", summary, report._schedule_partner)
    assert (
        "solved at the end 3/10 against 6/10" in line
        and "Fisher p = 0.37): **inconclusive with 10 seeds (about" in line
    )


def test_text_from_a_search_folder_never_becomes_markup(tmp_path):
    report = _results_report()
    folder = tmp_path / "tune_X"
    folder.mkdir()
    held = {
        "trial": 3, "returns": {"1000": 1.0, "1001": 2.0}, "mean": [1.5, 1.0, 2.0], "iqm": [1.5, 1.0, 2.0],
        "n_timesteps": 300, "n_eval_episodes": 1, "search_value": 1.0, "search_seeds": [0],
        "chosen_by": "x``\n\n.. raw:: html\n\n   <script>alert(1)</script>\n\n.. include:: /etc/passwd\n"
        "`link <javascript:alert(1)>`_",
        "candidates": [{"trial": 3, "mean": [1.5, 1.0, 2.0]}],
    }  # fmt: skip
    (folder / "final_check.json").write_text(json.dumps(held))
    (folder / "best_hyperparams.yml").write_text("Pendulum-v1:\n  n_timesteps: 300\n")
    (folder / "check_tuned.txt").write_text(".. raw:: html\n\n   <script>x</script>\n")
    text = "\n".join(report.tune_section(folder))
    directives = [line for line in text.splitlines() if line.startswith("..")]
    assert all(line.startswith(".. code-block::") for line in directives)  # every other ".." sits inside a literal
    assert "    .. raw:: html" in text  # check_tuned.txt shown as written, in a literal block
    assert "<script>alert(1)</script>" in text and "``x'' .. raw:: html <script>alert(1)</script>" in text
    for bad, message in (
        ({**held, "mean": "high"}, "mean is not [point, low, high]"),
        ({**held, "returns": {"1000": "1.0"}}, "a return is not a finite number"),
        ({k: v for k, v in held.items() if k != "trial"}, "missing trial"),
        ([1, 2], "not a held-out check"),
        ({**held, "trial": "3\n.. raw:: html"}, "trial is not an integer"),
    ):
        (folder / "final_check.json").write_text(json.dumps(bad))
        with pytest.raises(report.ReportError, match=re.escape(message)):
            report.tune_section(folder)
    (folder / "final_check.json").write_text("{not json")
    with pytest.raises(report.ReportError, match="cannot read"):
        report.tune_section(folder)


def test_the_page_refuses_a_bad_grid_or_folder_with_one_line_and_writes_nothing(tmp_path, capsys):
    report = _results_report()
    docs = tmp_path / "docs"
    docs.mkdir()
    grid = tmp_path / "grid"
    grid.mkdir()
    (grid / "study.db").write_text("this is not a database")
    out = docs / "results.rst"
    assert report.main(["--grid", str(grid), "--out", str(out)]) == 2
    assert "not an SQLite database" in capsys.readouterr().err and not out.exists()
    assert not (docs / "_static").exists()
    with pytest.raises(SystemExit) as exit_:
        report.main(["--grid", str(grid), "--out", str(out), "--static", str(tmp_path / ".." / "elsewhere")])
    assert exit_.value.code == 2 and "is not inside the page's folder" in capsys.readouterr().err


def test_the_page_names_the_zoo_entry_a_fetch_id_was_mapped_to():
    from sb3_ddpg_ext.compare.report import summarise

    mapped = "rl_zoo3's tqc.yml (entry FetchReach-v1); the Zoo's id of FetchReach-v4 (ZOO_ENV_IDS) `.. raw:: html`"
    runs = _records("zoo-tqc", "FetchReach-v4", [-2.0, -3.0]) + _records("ddpg-ext", "FetchReach-v4", [-2.0, -4.0])
    for run in runs:
        run.source = mapped if run.method == "zoo-tqc" else "hyperparams/ddpg_ext.yml (entry FetchReach-v4)"
    part = summarise(runs, ["ddpg-ext", "zoo-tqc"], reps=50)["FetchReach-v4"]
    lines = _results_report().env_section("FetchReach-v4", part)
    (line,) = [line for line in lines if line.startswith("* ``zoo-tqc``")]
    assert "FetchReach-v1" in line and "``.. raw" not in line  # inside one inline literal, its backquotes gone
    assert not any(line.startswith("* ``ddpg-ext``") for line in lines)  # its own entry: nothing to say


def test_the_page_names_the_best_arm_only_where_the_verdicts_tell_it_from_every_other():
    from sb3_ddpg_ext.compare.report import summarise

    solved, failed = 93.0, -0.5  # MountainCar's threshold is 90
    runs = (
        _records("ddpg-ext@pink", "MountainCarContinuous-v0", [solved + 0.1 * i for i in range(10)])
        + _records("ddpg-ext@gauss", "MountainCarContinuous-v0", [failed - 0.1 * i for i in range(10)])
        + _records("ddpg-ext@ou", "MountainCarContinuous-v0", [solved] * 8 + [failed] * 2)
    )
    report = _results_report()
    part = summarise(runs, reps=100)["MountainCarContinuous-v0"]
    line = report.best_arm(report.Family(), "g", "MountainCarContinuous-v0", part)
    assert "``ddpg-ext@pink`` did best (solved at the end 10/10)" in line and "No arm is the best yet" in line
    assert "cannot be told from ``ddpg-ext@ou`` (inconclusive" in line and "better than ``ddpg-ext@gauss``" in line
    clear = summarise([r for r in runs if r.method != "ddpg-ext@ou"] + _records(
        "ddpg-ext@ou", "MountainCarContinuous-v0", [failed] * 10), reps=100)["MountainCarContinuous-v0"]  # fmt: skip
    line = report.best_arm(report.Family(), "g", "MountainCarContinuous-v0", clear)
    assert line.startswith("* MountainCarContinuous-v0: the best arm is ``ddpg-ext@pink``")
    two = summarise([r for r in runs if r.method != "ddpg-ext@ou"], reps=100)["MountainCarContinuous-v0"]
    assert report.best_arm(report.Family(), "g", "MountainCarContinuous-v0", two) is None  # not an ablation
