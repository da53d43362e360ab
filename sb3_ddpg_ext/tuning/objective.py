"""
One trial: check its parameters, build its run on the one build path, train it with periodic evaluation, report to
Optuna and let the pruner stop it.

The order matters:

1. the trial's stored parameters (a retried trial's, or parameters queued with ``enqueue_trial``: a database anyone
   may write to) are checked by name and type against the space. They may be **a part of the space only**: Optuna
   writes a trial's parameters one storage call at a time, so a trial killed while its parameters were being
   sampled holds some of them, and the retry callback copies exactly those into its retry. The retry keeps them
   and samples the others (``trial.suggest_*`` returns a stored value, samples a missing one); nothing is built
   before the whole set is sampled and checked, so no run ever trains on a half-set;
2. the sampled parameters become a YAML-form entry (:meth:`SearchSpace.to_overrides`), checked by the package's
   reader (``EntryConfig.with_overrides``, the constructor's checks): a value that does not pass **refuses** the trial
   (FAILED, ``fail_reason`` in its user attributes) and stops the worker with the error, before anything is built;
3. only then the run is built (:func:`sb3_ddpg_ext.run.build.build_run`, seeded by
   :class:`sb3_ddpg_ext.common.seeding.Seeds`) and run through the run protocol
   (:func:`sb3_ddpg_ext.run.protocol.run_protocol`, without a folder: nothing is written) with the trial's evaluation
   (:class:`TrialEvaluator`).

**Seeds.** A trial trains ``seeds_per_trial`` runs, seeds ``seed, seed + 1, ...`` (the same for every trial, recorded in
the trial's user attributes ``seeds`` and ``seed_returns``), one after the other in the trial's worker; the workers run
trials in parallel (``--n-jobs``). Each run is evaluated on its separate evaluation env with deterministic actions every
``eval_freq`` env steps (the package's one schedule, :mod:`sb3_ddpg_ext.diagnostics.schedule`: when ``num_timesteps``
crosses a multiple of ``eval_freq``) once learning has started (evaluations of a policy that has not trained tell the
pruner nothing), and at the end. **Pruning follows the first seed's curve only**: its evaluations are reported
(``trial.report(value, step)``, the step being env steps) and ``trial.should_prune()`` may stop the trial (PRUNED)
during that run, so every trial's intermediate values are one seed's at one budget and compare with each other; the
later seeds run to the end. The trial's value is the mean (``--trial-aggregate mean``, the default) or the IQM (``iqm``)
of the seeds' last evaluations. Non-finite weights, losses or returns, and the ``FloatingPointError`` of DDPG's guard
(in any seed), end the trial FAILED with ``fail_reason`` and ``diverged`` in its user attributes; the search goes on. On
a goal-conditioned env (the Fetch tasks) each evaluation also records the success rate of its episodes (their
``is_success``), and the trial records each seed's last one in the user attribute ``seed_success_rates`` beside
``seed_returns``.
"""

import math
from collections.abc import Callable
from typing import Any

import optuna
from stable_baselines3.common.callbacks import BaseCallback

from sb3_ddpg_ext.common import guard
from sb3_ddpg_ext.config import EntryConfig, HyperparamsError
from sb3_ddpg_ext.config.space import SearchSpace
from sb3_ddpg_ext.diagnostics.schedule import EvaluationSchedule
from sb3_ddpg_ext.run.build import BuiltRun
from sb3_ddpg_ext.run.evaluation import evaluate
from sb3_ddpg_ext.run.folder import RunFolder
from sb3_ddpg_ext.run.protocol import Evaluator, run_protocol
from sb3_ddpg_ext.tuning.settings import TuneSettings, TuningError, aggregate, counts, learning_starts_of

__all__ = ["Objective", "TrialEvaluation", "TrialEvaluator"]


class TrialEvaluation(BaseCallback):
    """
    Evaluate every ``eval_freq`` env steps once learning has started (the package's schedule, the multiples at or
    before ``learning_starts`` skipped), report to the trial, stop when it should be pruned.

    :param trial: the Optuna trial (None: evaluate without reporting, a trial's later seeds)
    :param run: the run (built with an evaluation env)
    :param eval_freq: env steps between evaluations
    :param n_eval_episodes: episodes of each evaluation
    :param learning_starts: evaluations at or before this step are skipped
    """

    def __init__(self, trial: Any, run: BuiltRun, eval_freq: int, n_eval_episodes: int, learning_starts: int):
        super().__init__()
        self.trial = trial
        self.run = run
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.learning_starts = learning_starts
        self.schedule = EvaluationSchedule(eval_freq, skip_until=learning_starts)
        self.last_step: int | None = None
        self.last_value: float | None = None
        #: The last evaluation's success rate (None: the env reports no ``is_success``)
        self.last_success_rate: float | None = None
        self.pruned = False

    def _on_training_start(self) -> None:
        self.schedule.start(self.num_timesteps)

    def _on_step(self) -> bool:
        if not self.schedule.due(self.num_timesteps):
            return True
        self.evaluate()
        return not self.pruned

    def evaluate(self) -> float:
        """Evaluate now, report, and decide whether to prune. :return: the mean return"""
        step = int(self.run.model.num_timesteps)
        guard.check_model(self.run.model)
        successes: list[bool] = []

        def seen(local: dict[str, Any], _: Any) -> None:
            if local["done"] and "is_success" in local["info"]:
                successes.append(bool(local["info"]["is_success"]))

        mean, std = evaluate(self.run, self.n_eval_episodes, callback=seen)
        if not (math.isfinite(mean) and math.isfinite(std)):
            raise FloatingPointError(f"the evaluation at step {step} returned {mean} +/- {std}")
        self.last_step, self.last_value = step, mean
        complete = len(successes) == self.n_eval_episodes  # every episode reported one
        self.last_success_rate = sum(successes) / len(successes) if complete else None
        if self.trial is not None:
            self.trial.report(mean, step)
            if self.trial.should_prune():
                self.pruned = True
        return mean


class TrialEvaluator(Evaluator):
    """
    ``tune``'s evaluation of one seed's run: :class:`TrialEvaluation` during training, and at the end one more
    evaluation unless the last one was at the last step; a pruned run ends with ``optuna.TrialPruned``. The results
    are the last evaluation's ``mean_return`` and ``success_rate`` (nothing is written: a trial's run has no folder).

    :param trial: the Optuna trial (None: its evaluations are not reported)
    :param eval_freq: env steps between evaluations
    :param n_eval_episodes: episodes of each evaluation
    :param learning_starts: evaluations at or before this step are skipped
    """

    def __init__(self, trial: Any, eval_freq: int, n_eval_episodes: int, learning_starts: int):
        self.trial = trial
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.learning_starts = learning_starts
        self.callback: TrialEvaluation | None = None

    def callbacks(self, run: BuiltRun, folder: RunFolder | None) -> list[BaseCallback]:
        self.callback = TrialEvaluation(self.trial, run, self.eval_freq, self.n_eval_episodes, self.learning_starts)
        return [self.callback]

    def final(self, run: BuiltRun, learn_time: float) -> dict[str, Any]:
        callback = self.callback
        assert callback is not None
        if callback.pruned:
            raise optuna.TrialPruned(f"pruned at step {callback.last_step} (mean return {callback.last_value:.1f})")
        if callback.last_step != run.model.num_timesteps:
            callback.evaluate()  # the final evaluation (its pruning decision no longer matters)
        return {"mean_return": callback.last_value, "success_rate": callback.last_success_rate}


class Objective:
    """
    The objective of a worker: ``objective(trial) -> mean return`` (NaN for a trial that diverged, was refused or
    was not run, with the reason in its user attributes: Optuna records it FAILED without a traceback).

    :param settings: the search
    :param config: the entry trials start from
    :param space: the search space
    :param label: the worker's name (``host:pid:worker``), recorded with each trial
    :param log: where one-line messages go
    """

    def __init__(
        self,
        settings: TuneSettings,
        config: EntryConfig,
        space: SearchSpace,
        label: str,
        log: Callable[[str], None] = print,
    ):
        self.settings = settings
        self.config = config
        self.space = space
        self.label = label
        self.log = log
        #: The error of a refused trial: the worker stops with it
        self.refused: TuningError | None = None
        #: The success rate of the last seed's last evaluation (None: the env reports no ``is_success``)
        self.last_success_rate: float | None = None

    def __call__(self, trial: optuna.Trial) -> float:
        study = trial.study
        trials = study.get_trials(deepcopy=False)
        this = next(t for t in trials if t.number == trial.number)
        trial.set_user_attr("worker", self.label)
        stored = {**this.system_attrs.get("fixed_params", {}), **this.params}
        try:
            self.space.check_params(stored)
        except HyperparamsError as error:
            return self._refuse(trial, error)

        # Another worker may have started the last trial needed while this one was being created: do not run past
        # the count (the trials ahead of this one, finished or running, already make it)
        ahead = sum(1 for t in trials if t.number < trial.number and (counts(t) or t.state.name == "RUNNING"))
        if ahead >= self.settings.n_trials:
            trial.set_user_attr("fail_reason", f"not run: {ahead} trials ahead of it already make the count")
            if stored:  # a queued trial: queue it again for a later run of the search
                study.add_trial(
                    optuna.trial.create_trial(
                        state=optuna.trial.TrialState.WAITING,
                        params=this.params,
                        distributions=this.distributions,
                        user_attrs={k: v for k, v in this.user_attrs.items() if k != "worker"},
                        system_attrs=this.system_attrs,
                    )
                )
            return float("nan")

        try:
            self.space.suggest(trial)
            overrides = self.space.to_overrides(trial.params, self.config.hyperparams)
            config = self.config.with_overrides(overrides)
        except HyperparamsError as error:
            return self._refuse(trial, error)
        from sb3_ddpg_ext.common.files import to_yaml_safe

        trial.set_user_attr("hyperparams", to_yaml_safe(overrides))
        try:
            return self._train(trial, config)
        except FloatingPointError as error:
            reason = f"diverged: {error}"
            trial.set_user_attr("fail_reason", reason)
            trial.set_user_attr("diverged", True)
            self.log(f"trial {trial.number} {reason}")
            return float("nan")

    def _refuse(self, trial: optuna.Trial, error: HyperparamsError) -> float:
        message = (
            f"trial {trial.number} of study {self.settings.name!r} holds parameters that do not pass the checks, "
            f"refused before anything ran: {error}"
        )
        trial.set_user_attr("fail_reason", f"refused: {error}")
        self.refused = TuningError(message)
        return float("nan")

    def _train(self, trial: optuna.Trial, config: EntryConfig) -> float:
        """
        Train the trial's seeds one after the other (each its own run), seed 0's evaluations reported to the pruner;
        :return: the aggregate of the seeds' final returns
        """
        settings = self.settings
        returns: dict[str, float] = {}
        successes: dict[str, float] = {}
        trial.set_user_attr("seeds", settings.trial_seeds)
        trial.set_user_attr("seed_returns", returns)  # a retry inherits the killed trial's attributes: start afresh
        if "seed_success_rates" in trial.user_attrs:
            trial.set_user_attr("seed_success_rates", successes)
        for index, seed in enumerate(settings.trial_seeds):
            returns[str(seed)] = self.train_seed(trial if index == 0 else None, config, seed)
            trial.set_user_attr("seed_returns", returns)
            if self.last_success_rate is not None:
                successes[str(seed)] = self.last_success_rate
                trial.set_user_attr("seed_success_rates", successes)
        return aggregate(list(returns.values()), settings.trial_aggregate)

    def train_seed(
        self, trial: "optuna.Trial | None", config: EntryConfig, seed: int, evaluate_every: bool = True
    ) -> float:
        """
        One seed's run, evaluated every ``eval_freq`` steps once learning has started and at the end.

        :param trial: the trial to report to and be pruned by (None: the seed's evaluations are not reported)
        :param config: the checked entry
        :param seed: the run's seed
        :param evaluate_every: False: evaluate at the end only (the final check)
        :return: the last evaluation's mean return
        """
        settings = self.settings
        freq = settings.evaluation_freq if evaluate_every else config.n_timesteps + 1
        evaluator = TrialEvaluator(trial, freq, settings.n_eval_episodes, learning_starts_of(config))
        outcome = run_protocol(config, evaluator, seed, with_eval_env=True, verbose=0, device=settings.device)
        assert outcome.results["mean_return"] is not None
        self.last_success_rate = outcome.results["success_rate"]
        return float(outcome.results["mean_return"])
