"""
Saving, loading and resuming: what a model file and a checkpoint hold.

* :mod:`~sb3_ddpg_ext.persistence.manifest`: ``manifest.json`` beside SB3's ``data`` in every zip
  :meth:`sb3_ddpg_ext.DDPG.save` writes, and the weights-only load that rebuilds a model from it without unpickling
  (its private helpers: ``_codec``, the plain-JSON forms of values; ``_state``, the noise and exploration state);
* :mod:`~sb3_ddpg_ext.persistence.checkpoint`: checkpoints of a run every N steps, and the exact resume from one;
* :mod:`~sb3_ddpg_ext.persistence.resume_logs`: a resumed run's log files cut back to the checkpoint's step.

This ``__init__`` imports nothing: :mod:`sb3_ddpg_ext.ddpg` imports the manifest (below it, as SB3's algorithms
import ``common.save_util``), and the checkpoints import the algorithm (above it).
"""
