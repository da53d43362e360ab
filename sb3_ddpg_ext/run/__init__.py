"""
From configuration to a finished run: ``config -> build -> run -> results``.

* :mod:`~sb3_ddpg_ext.run.build`: THE path from a checked entry and a seed to envs, model and callbacks;
* :mod:`~sb3_ddpg_ext.run.folder`: run folders (``run.yml``, the resolved entry, the model, checkpoints);
* :mod:`~sb3_ddpg_ext.run.protocol`: the run protocol, the one sequence of a run of ``train``, ``compare`` and
  ``tune`` (begin or resume, build, restore, learn, save, final evaluation, complete or fail, close), which differ
  only in the evaluator they plug in and what they record;
* :mod:`~sb3_ddpg_ext.run.lifecycle`: its stages and the run's status (``run.yml``), and the final save of any
  algorithm, whole or absent;
* :mod:`~sb3_ddpg_ext.run.training`: ``train_and_save``, what ``sb3-ddpg-ext train`` runs;
* :mod:`~sb3_ddpg_ext.run.evaluation`: evaluating a run's model (``train``'s final evaluation, ``tune``'s trials) and
  ``train``'s periodic evaluation, its files whole or absent;
* :mod:`~sb3_ddpg_ext.run.resume`: a resume, planned once;
* :mod:`~sb3_ddpg_ext.run.goals`: goal-conditioned tasks (HER for goal envs only, ``is_success`` required), checked
  by ``compare`` and ``tune`` before anything runs.
"""
