"""
From configuration to a finished run: ``config -> build -> run -> results``.

* :mod:`~sb3_ddpg_ext.run.build`: THE path from a checked entry and a seed to envs, model and callbacks;
* :mod:`~sb3_ddpg_ext.run.folder`: run folders (``run.yml``, the resolved entry, the model, checkpoints);
* :mod:`~sb3_ddpg_ext.run.lifecycle`: one run's lifecycle (begin, build, learn, complete or fail, close), shared by
  ``train``, ``compare`` and ``tune``;
* :mod:`~sb3_ddpg_ext.run.training`: ``train_and_save``, what ``sb3-ddpg-ext train`` runs;
* :mod:`~sb3_ddpg_ext.run.goals`: goal-conditioned tasks (HER for goal envs only, ``is_success`` required), checked
  by ``compare`` and ``tune`` before anything runs.
"""
