"""
Hyperparameter search for DDPG on Optuna: ``sb3-ddpg-ext tune`` and its Python API.

* :mod:`~sb3_ddpg_ext.config.space`: the one DDPG search space (also the RL Zoo's sampler);
* :mod:`~sb3_ddpg_ext.tuning.space_file`: the space file, narrowing or widening it;
* :mod:`~sb3_ddpg_ext.tuning.settings`: what a search is, its budget checks, which trials count;
* :mod:`~sb3_ddpg_ext.tuning.objective`: one trial (checked, built on the build path, evaluated, pruned);
* :mod:`~sb3_ddpg_ext.tuning.study`: create, resume and check the study; the workers' loop; :func:`tune`;
* :mod:`~sb3_ddpg_ext.tuning.export`: the best entry, the CSV and the plots.

Storage, the job queue (:func:`sb3_ddpg_ext.distributed.run_trial`) and workers come from
:mod:`sb3_ddpg_ext.distributed`, shared with the comparison. Example::

    from sb3_ddpg_ext.tuning import TuneSettings, tune

    result = tune(TuneSettings("Pendulum-v1", n_trials=20, n_timesteps=20_000, output_dir="logs/tune"))
    print(result.best_value, result.files["best"])
"""

from sb3_ddpg_ext.config.space import Dimension, SearchSpace, default_space
from sb3_ddpg_ext.tuning.settings import TuneSettings, TuningError, counts
from sb3_ddpg_ext.tuning.space_file import load_space
from sb3_ddpg_ext.tuning.study import PRUNERS, SAMPLERS, TuneResult, open_study, tune

__all__ = [
    "PRUNERS",
    "SAMPLERS",
    "Dimension",
    "SearchSpace",
    "TuneResult",
    "TuneSettings",
    "TuningError",
    "counts",
    "default_space",
    "load_space",
    "open_study",
    "tune",
]
