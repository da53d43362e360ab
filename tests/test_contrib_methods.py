"""
sb3-contrib's methods in ``compare`` (the ``tqc`` and ``crossq`` presets, ``zoo-tqc`` and ``zoo-crossq``), the Zoo's
Fetch ids, goal-conditioned tasks (success rates, HER and ``is_success`` refusals) and the Zoo path for robotics.

The quick tests use a toy goal env defined here (a point moved toward a goal, ten steps an episode); the Fetch ones
need gymnasium-robotics with a MuJoCo it runs on (3.3.7 here, see DESIGN.md) and are skipped elsewhere.
"""

import csv
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import optuna
import pytest
import torch as th
from gymnasium import spaces

sb3_contrib = pytest.importorskip("sb3_contrib", reason="the tqc/crossq methods need sb3-contrib")

from sb3_contrib import TQC, CrossQ  # noqa: E402
from sb3_contrib.common.torch_layers import BatchRenorm  # noqa: E402
from stable_baselines3 import HerReplayBuffer  # noqa: E402

from sb3_ddpg_ext.cli import main  # noqa: E402
from sb3_ddpg_ext.common.errors import NonFiniteError  # noqa: E402
from sb3_ddpg_ext.common.guard import check_model  # noqa: E402
from sb3_ddpg_ext.compare.cell import CellSpec, algo_key, check_cell_attrs  # noqa: E402
from sb3_ddpg_ext.compare.methods import (  # noqa: E402
    ZOO_ENV_IDS,
    list_methods,
    resolve_method,
    zoo_entry,
    zoo_entry_note,
)
from sb3_ddpg_ext.config import HyperparamsError  # noqa: E402
from sb3_ddpg_ext.diagnostics import QStatsCallback, critic_q_values, critic_value, evaluate_with_q  # noqa: E402
from sb3_ddpg_ext.presets import get_preset  # noqa: E402
from sb3_ddpg_ext.run.build import build_run, make_env, resolve_config  # noqa: E402


class GoalToy(gym.Env):
    """
    A point in the plane moved by its action toward a goal: Dict observations of a goal env, ten-step episodes,
    ``compute_reward`` for HER. ``success``: ``"distance"`` (within 0.2 of the goal), ``"alternate"`` (episodes
    0, 2, 4... of this env succeed, whatever the policy does) or ``"none"`` (no ``is_success`` in the info).
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, success: str = "distance", render_mode: str | None = None):
        box = spaces.Box(-5.0, 5.0, (2,), dtype=np.float32)
        self.observation_space = spaces.Dict(observation=box, achieved_goal=box, desired_goal=box)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.success = success
        self.render_mode = render_mode
        self.episode = -1

    def _obs(self) -> dict:
        return {"observation": self.pos.copy(), "achieved_goal": self.pos.copy(), "desired_goal": self.goal.copy()}

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        self.pos = np.zeros(2, dtype=np.float32)
        self.goal = self.np_random.uniform(-1.0, 1.0, 2).astype(np.float32)
        return self._obs(), {}

    def compute_reward(self, achieved_goal, desired_goal, info):
        return -(np.linalg.norm(achieved_goal - desired_goal, axis=-1) > 0.2).astype(np.float32)

    def step(self, action):
        self.pos = np.clip(self.pos + 0.5 * np.asarray(action, dtype=np.float32), -5.0, 5.0)
        self.t += 1
        reward = float(self.compute_reward(self.pos, self.goal, {}))
        info = {}
        if self.success == "distance":
            info["is_success"] = float(reward == 0.0)
        elif self.success == "alternate":
            info["is_success"] = float(self.episode % 2 == 0)
        return self._obs(), reward, False, self.t >= 10, info


for _name, _success in (("GoalToy-v0", "distance"), ("GoalToyAlternate-v0", "alternate"), ("GoalToyMute-v0", "none")):
    if _name not in gym.registry:
        gym.register(_name, entry_point=GoalToy, kwargs={"success": _success})

TOY_ENTRY = """
GoalToy-v0: &toy
  n_timesteps: 200
  policy: 'MultiInputPolicy'
  learning_starts: 50
  batch_size: 16
  buffer_size: 2000
  replay_buffer_class: 'HerReplayBuffer'
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=2)"
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[8, 8])"
GoalToyMute-v0:
  <<: *toy
Pendulum-v1:
  n_timesteps: 200
  policy: 'MlpPolicy'
  learning_starts: 50
  replay_buffer_class: 'HerReplayBuffer'
  policy_kwargs: "dict(net_arch=[8, 8])"
"""


@pytest.fixture
def toy_file(tmp_path):
    path = tmp_path / "toy.yml"
    path.write_text(TOY_ENTRY)
    return path


def fetch_or_skip(env_id: str = "FetchReach-v4") -> None:
    try:
        from sb3_ddpg_ext.config import ensure_env_registered

        ensure_env_registered(env_id)
        gym.make(env_id).close()
    except Exception as error:  # MuJoCo versions that Fetch does not run on (see DESIGN.md)
        pytest.skip(f"{env_id} cannot be built here: {error}")


# --- the methods -----------------------------------------------------------------------------------------------------


def test_the_methods_are_listed_and_their_cells_pass_the_rules():
    assert {"tqc", "crossq", "zoo-tqc", "zoo-crossq"} <= set(list_methods())
    for method, algo in (("tqc", "tqc"), ("crossq", "crossq"), ("zoo-tqc", "tqc"), ("zoo-crossq", "crossq")):
        config = resolve_method(method, "Pendulum-v1", n_timesteps=100)
        assert algo_key(config) == algo
        cell = CellSpec(method, "Pendulum-v1", 0, algo, config.to_yaml(), "here", 100, 50, 1)
        assert check_cell_attrs(cell.to_attrs())["algo"] == algo
        assert cell.config().algo_class is config.algo_class


@pytest.mark.parametrize(
    ("name", "algo_class", "attributes"),
    [
        ("tqc", TQC, ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma",
                      "top_quantiles_to_drop_per_net", "target_entropy")),
        ("crossq", CrossQ, ("learning_rate", "buffer_size", "learning_starts", "batch_size", "gamma",
                            "policy_delay", "target_entropy")),
    ],
)  # fmt: skip
def test_the_contrib_presets_are_the_classes_own_defaults(name, algo_class, attributes):
    env = gym.make("Pendulum-v1")
    preset_class, kwargs = get_preset(name, env.action_space)
    assert preset_class is algo_class
    preset, default = preset_class(env=env, seed=0, **kwargs), algo_class("MlpPolicy", env, seed=0)
    for attribute in attributes:
        assert getattr(preset, attribute) == getattr(default, attribute), attribute
    assert preset.ent_coef == default.ent_coef == "auto"
    # the same networks, layer by layer, and the same optimiser settings (CrossQ's Adam betas (0.5, 0.999))
    shapes = {key: tuple(value.shape) for key, value in preset.policy.state_dict().items()}
    assert shapes == {key: tuple(value.shape) for key, value in default.policy.state_dict().items()}
    assert preset.critic.optimizer.defaults["betas"] == default.critic.optimizer.defaults["betas"]
    if name == "crossq":
        assert shapes["critic.qf0.4.weight"] == (1024, 1024)
        assert preset.critic.optimizer.defaults["betas"] == (0.5, 0.999)
        assert any(isinstance(module, BatchRenorm) for module in preset.critic.modules())
    else:
        assert (preset.critic.n_quantiles, preset.critic.n_critics) == (25, 2)


def test_zoo_methods_read_sb3_contribs_zoo_files():
    tqc = resolve_method("zoo-tqc", "MountainCarContinuous-v0")
    assert tqc.algo_class is TQC and tqc.entry == "MountainCarContinuous-v0" and tqc.model_kwargs["use_sde"]
    crossq = resolve_method("zoo-crossq", "Pendulum-v1", n_timesteps=300)
    assert crossq.algo_class is CrossQ and crossq.model_kwargs["policy_delay"] == 2 and crossq.n_timesteps == 300
    assert zoo_entry_note("zoo-tqc", "Pendulum-v1") is None  # the env's own entry: nothing to say
    assert "nearest version" in zoo_entry_note("zoo-tqc", "HalfCheetah-v5")


def test_fetch_ids_map_to_the_zoos_v1_entries_and_never_to_its_default():
    assert ZOO_ENV_IDS["FetchReach-v4"] == "FetchReach-v1" and ZOO_ENV_IDS["FetchPush-v4"] == "FetchPush-v1"
    entries = {"default": {"policy": "MlpPolicy"}, "FetchReach-v1": {}, "FetchReach-v3": {}}
    assert zoo_entry(entries, "FetchReach-v4") == ("FetchReach-v1", "zoo id")  # the table, not the nearest version
    entry, why = zoo_entry({"default": {"policy": "MlpPolicy"}}, "FetchPush-v4")
    assert entry is None and "'FetchPush-v1'" in why
    assert zoo_entry({"default": {}}, "Pendulum-v1") == ("default", "default")  # other envs: as before


def test_fetch_zoo_entries_resolve_with_her_or_are_refused():
    fetch_or_skip()
    tqc = resolve_method("zoo-tqc", "FetchReach-v4")
    assert tqc.entry == "FetchReach-v1" and tqc.model_kwargs["replay_buffer_class"] is HerReplayBuffer
    assert tqc.algo_class is TQC and tqc.model_kwargs["policy"] == "MultiInputPolicy"
    note = zoo_entry_note("zoo-tqc", "FetchReach-v4")
    assert "'FetchReach-v1'" in note and "ZOO_ENV_IDS" in note
    assert resolve_method("zoo-sac", "FetchReach-v4").entry == "FetchReach-v1"
    assert resolve_method("zoo-tqc", "FetchPush-v4").entry == "FetchPush-v1"
    for method, env_id in (("zoo-ddpg", "FetchReach-v4"), ("zoo-td3", "FetchReach-v4"),
                           ("zoo-crossq", "FetchReach-v4"), ("zoo-sac", "FetchPush-v4")):  # fmt: skip
        with pytest.raises(HyperparamsError, match=f"{method} cannot run on {env_id}: no entry for"):
            resolve_method(method, env_id)


# --- the critic's value and the guard ---------------------------------------------------------------------------------


def contrib_model(algo_class, **kwargs):
    kwargs.setdefault("policy_kwargs", dict(net_arch=[16, 16]))
    return algo_class("MlpPolicy", "Pendulum-v1", learning_starts=20, batch_size=8, seed=0, **kwargs)


def batch(model, n=8):
    model.learn(40)
    data = model.replay_buffer.sample(n)
    return data.observations, data.actions


def test_tqcs_value_is_the_mean_over_quantiles_and_critics():
    model = contrib_model(TQC)
    obs, actions = batch(model)
    with th.no_grad():
        atoms = model.critic(obs, actions)  # (batch, critics, quantiles)
    per_critic = critic_q_values(model, obs, actions)
    assert len(per_critic) == 2
    for i, values in enumerate(per_critic):
        th.testing.assert_close(values, atoms[:, i, :].mean(dim=1))
    th.testing.assert_close(critic_value(model, obs, actions), atoms.mean(dim=(1, 2)))
    assert not th.allclose(critic_value(model, obs, actions), per_critic[0])  # not one critic's


def test_crossqs_critics_are_read_in_eval_mode_and_their_statistics_left_alone():
    model = contrib_model(CrossQ, policy_kwargs=dict(net_arch=[16, 16], renorm_warmup_steps=10))
    obs, actions = batch(model)
    model.policy.set_training_mode(True)  # as train() leaves it: a forward pass would update the statistics
    before = {k: v.clone() for k, v in model.policy.state_dict().items() if k.endswith(("ra_mean", "ra_var"))}
    values = critic_q_values(model, obs, actions)
    after = {k: v for k, v in model.policy.state_dict().items() if k.endswith(("ra_mean", "ra_var"))}
    assert before and all(th.equal(before[k], after[k]) for k in before)
    assert model.policy.training and model.critic.training  # each module's mode given back
    model.critic.set_training_mode(False)
    with th.no_grad():
        expected = model.critic(obs, actions)
    th.testing.assert_close(values[0], expected[0].reshape(-1))
    th.testing.assert_close(values[1], expected[1].reshape(-1))
    th.testing.assert_close(critic_value(model, obs, actions), expected[0].reshape(-1))
    stats = QStatsCallback(histogram=False)
    stats.init_callback(model)
    assert {"q_mean", "q1_mean", "q2_mean", "q_min_critics_mean"} <= set(stats.record())


def test_the_guard_catches_a_nan_in_crossqs_batch_statistics():
    model = contrib_model(CrossQ)
    check_model(model)
    name = next(k for k in model.policy.state_dict() if k.endswith("ra_var"))
    model.policy.get_buffer(name)[0] = float("nan")
    with pytest.raises(NonFiniteError, match=f"the statistics {name}"):
        check_model(model)


# --- success rates ---------------------------------------------------------------------------------------------------


def test_evaluations_record_the_success_rate_of_a_goal_env_and_none_elsewhere(toy_file):
    from stable_baselines3.common.env_util import make_vec_env

    # the preset on the toy's entry (HER, MultiInputPolicy)
    toy = resolve_method("tqc", "GoalToy-v0", toy_file, overrides={"buffer_size": 2000})
    model = TQC(env=make_env(toy, n_envs=1, seed=0), seed=0, **toy.model_kwargs)
    result = evaluate_with_q(model, make_env(toy, n_envs=1, seed=1), 3)
    assert result["success_rate"] is not None and 0.0 <= result["success_rate"] <= 1.0
    # episodes 0 and 2 of this env succeed, whatever the policy does: 2 of 4
    assert evaluate_with_q(model, make_vec_env("GoalToyAlternate-v0", n_envs=1, seed=0), 4)["success_rate"] == 0.5
    small = {"policy_kwargs": "dict(net_arch=[8])", "buffer_size": 1000}
    pendulum = build_run(resolve_method("tqc", "Pendulum-v1", overrides=small))
    assert evaluate_with_q(pendulum.model, pendulum.eval_env, 1)["success_rate"] is None
    pendulum.close()


def test_a_goal_env_through_compare_reports_its_success_rates(tmp_path, toy_file, capsys):
    output = tmp_path / "out"
    args = ["compare", "--env", "GoalToy-v0", "--presets", "tqc", "--hyperparams", str(toy_file),
            "--seeds", "1", "--n-timesteps", "80", "--eval-freq", "40", "--n-eval-episodes", "2",
            "--override", "buffer_size=2000",
            "--n-jobs", "1", "--bootstrap-reps", "50", "--output", str(output), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    with open(output / "evaluations.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 2 and all(0.0 <= float(row["success_rate"]) <= 1.0 for row in rows)
    study = optuna.load_study(study_name="compare", storage=f"sqlite:///{output / 'study.db'}")
    for trial in study.trials:
        evaluations = trial.user_attrs["result_evaluations"]
        assert trial.user_attrs["result_final_success_rate"] == evaluations[-1]["success_rate"]
    report = (output / "report.md").read_text()
    assert "success rate" in report
    # where each method's entry came from, quoted as stored
    assert f"- tqc: `{toy_file} with preset 'tqc' (entry GoalToy-v0)`" in report
    # a goal env's runs are scored by their success rate, in runs.csv as in the verdicts
    with open(output / "runs.csv") as file:
        (run,) = list(csv.DictReader(file))
    final = np.mean([e["success_rate"] for e in study.trials[0].user_attrs["result_evaluations"]][-3:])
    assert float(run["final_score"]) == pytest.approx(final) and run["solved"] == str(int(final >= 0.9))


def test_a_goal_envs_learning_curve_is_its_success_rate(tmp_path):
    from sb3_ddpg_ext.compare.plots import plot_learning_curves
    from sb3_ddpg_ext.compare.report import RunRecord

    def run(env_id, seed, rated):
        evaluations = [
            {"step": step, "mean_return": -50.0 + step, "bias": 0.0, "success_rate": step / 4 if rated else None}
            for step in (1, 2, 3, 4)
        ]
        return RunRecord("m", env_id, seed, seed, {}, evaluations)

    drawn = {}

    def record(axis_label):
        drawn.setdefault("labels", []).append(axis_label)

    import matplotlib.axes

    original = matplotlib.axes.Axes.set_ylabel
    matplotlib.axes.Axes.set_ylabel = lambda self, label, *a, **k: (record(label), original(self, label, *a, **k))[1]
    try:
        records = [run("Goal-v0", 0, True), run("Goal-v0", 1, True), run("Flat-v0", 0, False)]
        path = plot_learning_curves(records, tmp_path / "curves.png", reps=20)
    finally:
        matplotlib.axes.Axes.set_ylabel = original
    assert path.stat().st_size > 0
    assert sorted(drawn["labels"]) == ["evaluation return (IQM)", "success rate of the episodes (IQM)"]


def test_stored_entry_text_cannot_break_out_of_the_reports_code_span():
    from sb3_ddpg_ext.compare.report import entry_lines

    part = {"methods": ["m"], "table": {"m": {"entries": ["a`b <script>\n# title"]}}}
    (line,) = [line for line in entry_lines(part) if line.startswith("- m")]
    assert line == "- m: `a'b <script> # title`"


# --- bad input -------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("env", "presets", "extra", "message"),
    [
        ("Pendulum-v1", "tqc,nope", [], "unknown preset(s) nope"),
        ("Pendulum-v1", "ddpg-ext", [], "HER needs a goal env"),  # the file's Pendulum entry asks for HER
        ("GoalToyMute-v0", "ddpg-ext", [], "'is_success'"),
        ("FetchReach-v9", "ddpg-ext", [], "unknown env id 'FetchReach-v9'"),
        ("FetchReach-v4", "zoo-crossq", [], "zoo-crossq cannot run on FetchReach-v4: no entry for 'FetchReach-v1'"),
        ("GoalToy-v0", "crossq", [], "CrossQ has no 'MultiInputPolicy': it cannot take Dict observations"),
    ],
)
def test_bad_goal_inputs_exit_2_with_one_line_and_nothing_written(tmp_path, toy_file, capsys, env, presets, extra,
                                                                   message):  # fmt: skip
    if env.startswith("Fetch"):
        fetch_or_skip()
    output = tmp_path / "out"
    args = ["compare", "--env", env, "--presets", presets, "--hyperparams", str(toy_file), "--seeds", "1",
            "--n-timesteps", "100", "--eval-freq", "50", "--output", str(output), *extra]  # fmt: skip
    with pytest.raises(SystemExit) as raised:
        sys.exit(main(args))
    assert raised.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in error and "Traceback" not in error
    assert not output.exists()


@pytest.mark.parametrize(
    ("env", "message"), [("Pendulum-v1", "HER needs a goal env"), ("GoalToyMute-v0", "is_success")]
)
def test_tune_refuses_the_same_goal_inputs(tmp_path, toy_file, capsys, env, message):
    output = tmp_path / "tune"
    args = ["tune", "--env", env, "--hyperparams", str(toy_file), "--n-trials", "1", "--n-timesteps", "100",
            "--output", str(output)]  # fmt: skip
    assert main(args) == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in error and "Traceback" not in error
    assert not output.exists()


# --- through the real command (slow) ---------------------------------------------------------------------------------

CONTRIB_OVERRIDES = ["--override", "learning_starts=100", "--override", "policy_kwargs=dict(net_arch=[32, 32])",
                     "--override", "buffer_size=5000"]  # fmt: skip


@pytest.mark.slow
def test_compare_runs_the_contrib_methods_on_pendulum(tmp_path, capsys):
    output = tmp_path / "out"
    args = ["compare", "--env", "Pendulum-v1", "--presets", "tqc,crossq,zoo-tqc,zoo-crossq", "--seeds", "1",
            "--n-timesteps", "300", "--eval-freq", "150", "--n-eval-episodes", "1", *CONTRIB_OVERRIDES,
            "--bootstrap-reps", "50", "--output", str(output), "--no-progress", "--save-models"]  # fmt: skip
    assert main(args) == 0
    report = (output / "report.md").read_text()
    for method, algo_class in (("tqc", TQC), ("crossq", CrossQ), ("zoo-tqc", TQC), ("zoo-crossq", CrossQ)):
        assert f"| {method} | 1 |" in report
        run = output / "runs" / method / "Pendulum-v1_seed0"
        evaluations = json.loads((run / "evaluations.json").read_text())
        assert [e["step"] for e in evaluations] == [150, 300]
        assert all(e["success_rate"] is None and np.isfinite(e["bias"]) for e in evaluations)
        assert len(evaluations[-1]["critic_biases"]) == 2
        # SB3's zip, readable by unpickling only (the loading rule of SB3's TD3 and SAC)
        model = algo_class.load(run / "model.zip", device="cpu")
        assert model.num_timesteps == 300
    assert (output / "learning_curves.png").is_file() and (output / "overestimation.png").is_file()


@pytest.mark.slow
def test_compare_runs_ddpg_and_zoo_tqc_with_her_on_fetch_reach(tmp_path, capsys):
    fetch_or_skip()
    output = tmp_path / "out"
    args = ["compare", "--env", "FetchReach-v4", "--presets", "ddpg-ext,zoo-tqc", "--seeds", "1",
            "--n-timesteps", "200", "--eval-freq", "100", "--n-eval-episodes", "2", "--override",
            "learning_starts=100", "--override", "buffer_size=5000", "--bootstrap-reps", "50",
            "--output", str(output), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "zoo-tqc on FetchReach-v4: rl_zoo3's tqc.yml entry 'FetchReach-v1'" in out
    study = optuna.load_study(study_name="compare", storage=f"sqlite:///{output / 'study.db'}")
    sources = {t.user_attrs["method"]: t.user_attrs["source"] for t in study.trials}
    assert "ZOO_ENV_IDS" in sources["zoo-tqc"] and "ZOO_ENV_IDS" not in sources["ddpg-ext"]
    for trial in study.trials:
        assert trial.user_attrs["result_final_success_rate"] in (0.0, 0.5, 1.0)
        assert trial.user_attrs["algo"] == {"ddpg-ext": "ddpg_ext", "zoo-tqc": "tqc"}[trial.user_attrs["method"]]
    report = (output / "report.md").read_text()
    assert "success rate" in report and "| ddpg-ext |" in report and "| zoo-tqc |" in report
    # the report says which Zoo entry a -v4 id was mapped to
    (line,) = [line for line in report.splitlines() if line.startswith("- zoo-tqc: ")]
    assert "'FetchReach-v1'" in line and "ZOO_ENV_IDS" in line


@pytest.mark.slow
def test_zoo_trains_ddpg_ext_with_her_on_fetch_reach_and_enjoy_replays_it(tmp_path, capsys):
    from sb3_ddpg_ext import DDPG, zoo

    fetch_or_skip()
    logs = tmp_path / "logs"
    status = zoo.main(["train", "--algo", "ddpg_ext", "--env", "FetchReach-v4", "-f", str(logs), "--seed", "1",
                       "-n", "200", "--eval-freq", "-1", "-params", "learning_starts:100",
                       "policy_kwargs:dict(net_arch=[16])", "buffer_size:5000"])  # fmt: skip
    assert status == 0
    run = logs / "ddpg_ext" / "FetchReach-v4_1"
    assert (run / "FetchReach-v4.zip").is_file() and (run / "FetchReach-v4" / "vecnormalize.pkl").is_file()
    env = make_env(resolve_config("FetchReach-v4"), n_envs=1, seed=0)
    model = DDPG.load(run / "FetchReach-v4.zip", env=env)  # weights-only: our manifest
    assert isinstance(model.replay_buffer, HerReplayBuffer)  # HER from our YAML, in the Zoo's format
    assert model.num_timesteps == 200
    env.close()
    capsys.readouterr()
    enjoy = ["enjoy", "--algo", "ddpg_ext", "--env", "FetchReach-v4", "-f", str(logs), "--no-render", "-n", "100"]
    assert zoo.main(enjoy) == 2  # vecnormalize.pkl can only be unpickled
    assert "--unsafe-pickle" in capsys.readouterr().err
    assert zoo.main([*enjoy, "--unsafe-pickle"]) == 0  # our own files, just written
    out = capsys.readouterr().out
    assert "Success rate" in out and "Episode Reward" in out


def test_fetch_entries_of_our_file_set_her_in_the_zoos_format():
    from sb3_ddpg_ext.config import DEFAULT_HYPERPARAMS, load_hyperparams_file

    entries = load_hyperparams_file(Path(DEFAULT_HYPERPARAMS))
    for env_id in ("FetchReach-v4", "FetchPush-v4", "FetchSlide-v4", "FetchPickAndPlace-v4"):
        entry = entries[env_id]
        assert entry["policy"] == "MultiInputPolicy" and entry["replay_buffer_class"] == "HerReplayBuffer"
        assert "goal_selection_strategy" in entry["replay_buffer_kwargs"]


def test_the_throughput_benchmark_prints_its_table_and_the_cpu(tmp_path):
    import subprocess

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "perf" / "contrib_throughput.py"
    command = [sys.executable, str(script), "--envs", "Pendulum-v1", "--methods", "tqc", "zoo-crossq", "--steps", "5",
               "--warmup", "0", "--override", "policy_kwargs=dict(net_arch=[8])"]  # fmt: skip
    out = subprocess.run(command, capture_output=True, text=True, check=True, timeout=300).stdout
    rows = [line for line in out.splitlines() if line.startswith("Pendulum-v1 | ")]
    assert [row.split(" | ")[1] for row in rows] == ["tqc", "zoo-crossq"]
    assert all(float(row.split(" | ")[-1]) > 0 for row in rows)
    assert "CPU: " in out and "load average" in out


def test_tune_records_each_seeds_success_rate_on_a_goal_env(tmp_path, toy_file):
    output = tmp_path / "tune"
    args = ["tune", "--env", "GoalToy-v0", "--hyperparams", str(toy_file), "--n-trials", "1", "--n-timesteps", "100",
            "--eval-freq", "50", "--n-eval-episodes", "2", "--seeds-per-trial", "2", "--final-seeds", "0",
            "--n-jobs", "1", "--output", str(output), "--no-progress-bar"]  # fmt: skip
    assert main(args) == 0
    study = optuna.load_study(study_name=None, storage=f"sqlite:///{next(output.glob('*.db'))}")
    trial = study.trials[0]
    assert set(trial.user_attrs["seed_success_rates"]) == set(trial.user_attrs["seed_returns"]) == {"0", "1"}
    assert all(0.0 <= rate <= 1.0 for rate in trial.user_attrs["seed_success_rates"].values())


# --- SB3's own DDPG with our entry (the robotics row's "same settings, other implementation") -----------------------


def _entry_file(tmp_path, **keys):
    import yaml

    entry = {"n_timesteps": 300, "policy": "MlpPolicy", "learning_starts": 100, "buffer_size": 1000,
             "noise_type": "normal", "noise_std": 0.1, "policy_kwargs": "dict(net_arch=[16])", **keys}  # fmt: skip
    path = tmp_path / "entries.yml"
    path.write_text(yaml.safe_dump({"Pendulum-v1": entry}))
    return path


def test_sb3_ddpg_entry_runs_our_entry_on_sb3s_ddpg(tmp_path, capsys):
    from stable_baselines3 import DDPG as SB3DDPG

    path = _entry_file(tmp_path, actor_learning_rate=5e-4, critic_learning_rate=5e-4, tau=0.01)
    ours = resolve_method("ddpg-ext", "Pendulum-v1", path)
    theirs = resolve_method("sb3-ddpg-entry", "Pendulum-v1", path)
    assert theirs.algo_class is SB3DDPG and theirs.model_kwargs["learning_rate"] == 5e-4
    shared = {k: v for k, v in ours.model_kwargs.items() if not k.endswith("learning_rate")}
    assert {k: theirs.model_kwargs[k] for k in shared} == shared and theirs.noise_std == ours.noise_std
    output = tmp_path / "out"
    args = ["compare", "--env", "Pendulum-v1", "--presets", "ddpg-ext,sb3-ddpg-entry", "--hyperparams", str(path),
            "--seeds", "1", "--n-timesteps", "300", "--eval-freq", "150", "--n-eval-episodes", "1", "--n-jobs", "1",
            "--bootstrap-reps", "50", "--output", str(output), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    study = optuna.load_study(study_name="compare", storage=f"sqlite:///{output / 'study.db'}")
    algos = {t.user_attrs["method"]: t.user_attrs["algo"] for t in study.trials if t.state.name == "COMPLETE"}
    assert algos == {"ddpg-ext": "ddpg_ext", "sb3-ddpg-entry": "sb3-ddpg"}


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"actor_learning_rate": 1e-3, "critic_learning_rate": 1e-4}, "one learning_rate for the actor and the critic"),
        ({"actor_learning_rate": 1e-3}, "key 'actor_learning_rate'"),
        ({"noise_schedule": "lin_1_0.1"}, "noise_schedule"),
        ({"critic_weight_decay": 0.01}, "critic_weight_decay"),
    ],
)
def test_sb3_ddpg_entry_refuses_what_sb3s_ddpg_cannot_run_naming_the_key(tmp_path, capsys, keys, message):
    path = _entry_file(tmp_path, **keys)
    with pytest.raises(HyperparamsError, match=message):
        resolve_method("sb3-ddpg-entry", "Pendulum-v1", path)
    args = ["compare", "--env", "Pendulum-v1", "--presets", "sb3-ddpg-entry", "--hyperparams", str(path),
            "--seeds", "1", "--n-timesteps", "300", "--eval-freq", "150", "--output", str(tmp_path / "out"),
            "--no-progress"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not (tmp_path / "out").exists()
