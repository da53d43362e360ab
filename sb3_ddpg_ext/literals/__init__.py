"""
The Python-literal strings that Zoo-format files and model files hold (``policy_kwargs: "dict(net_arch=[64, 64])"``,
``nn.ReLU``, schedules), parsed without ``eval`` (this ``__init__`` imports nothing):

* :mod:`~sb3_ddpg_ext.literals.safe_names`: the names the parser knows (:data:`SAFE_NAMES`: activation functions,
  optimisers, replay buffers, features extractors, the schedules of :mod:`sb3_ddpg_ext.schedules`);
* :mod:`~sb3_ddpg_ext.literals.safe_eval`: the parser (:func:`~sb3_ddpg_ext.literals.safe_eval.safe_eval`).

Above the schedules (the names include them) and below the model file's code (:mod:`sb3_ddpg_ext.persistence`) and
the YAML reader (:mod:`sb3_ddpg_ext.config`, whose ``safe_eval`` and ``SAFE_NAMES`` are these).
"""
