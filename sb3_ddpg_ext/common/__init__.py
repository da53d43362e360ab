"""
What every layer of the package shares, at the bottom of its imports (this ``__init__`` imports nothing, so that a
module here never pulls in another):

* :mod:`~sb3_ddpg_ext.common.errors`: the package's exceptions (``HyperparamsError``, ``NonFiniteError``);
* :mod:`~sb3_ddpg_ext.common.constants`: choices shared by the constructor and the YAML reader;
* :mod:`~sb3_ddpg_ext.common.validation`: the one copy of the value checks (NumPy scalars accepted, booleans refused);
* :mod:`~sb3_ddpg_ext.common.guard`: the NaN/inf guard (losses, Q-values, weights, rewards, observations);
* :mod:`~sb3_ddpg_ext.common.seeding`: the seeding rule of a run (:class:`~sb3_ddpg_ext.common.seeding.Seeds`);
* :mod:`~sb3_ddpg_ext.common.files`: atomic writes and the record of versions.

``common.safe_eval`` and ``common.safe_names`` are aliases of :mod:`sb3_ddpg_ext.literals` (0.2.0's paths): the names
the safe parser knows include the schedules, which stand on this package. ``common.arguments`` is an alias of
:mod:`sb3_ddpg_ext.ddpg_arguments` (0.2.0's path): DDPG's own argument checks sit beside the algorithm.
"""
