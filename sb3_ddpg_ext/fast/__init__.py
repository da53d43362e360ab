"""
The fast DDPG update behind :meth:`sb3_ddpg_ext.DDPG.train` (``train_impl="fast"``, the default).

It is the update of the reference path of ``DDPG.train`` (Bellman target from the target networks, critic regression,
actor ascent on ``Q(s, mu(s))`` with the critic held fixed, soft target updates) for the common case where actor and
critic are plain MLPs (``nn.Linear`` followed by ``ReLU`` or ``Tanh``) on flat observations. There PyTorch's eager
autograd and ``torch.optim`` spend more time on bookkeeping than on arithmetic, so this package does without them:

* the forward and backward passes are written out (:mod:`~sb3_ddpg_ext.fast.layers`): per layer one ``addmm``
  forward, one ``mm`` for the weight gradient (the transposed product for a layer with a handful of inputs), one
  ``sum`` for the bias gradient and one ``mm`` for the input gradient, and the activation's backward in place; no
  autograd graph. The actor's loss is back-propagated through the critic to the action columns only: no gradient of
  the critic's weights is ever formed in the actor's step;
* each network's parameters live in one flat buffer (:mod:`~sb3_ddpg_ext.fast.flat`: every ``nn.Parameter``
  becomes a view of it, ``p.grad`` a view of a flat gradient buffer, the optimizer's ``exp_avg``/``exp_avg_sq``/
  ``step`` views of flat state buffers), so Adam runs as one call of PyTorch's fused kernel per network and each
  soft update as one ``lerp_``, instead of several passes per parameter tensor;
* a batch is gathered straight from a plain ``ReplayBuffer``'s arrays into preallocated tensors
  (:mod:`~sb3_ddpg_ext.fast.sampler`), drawing the indices with the same ``np.random`` calls as
  ``ReplayBuffer.sample``;
* the logged values are computed and read once per ``train()`` call, not three times per gradient step;
* small networks train on one thread (see :data:`SINGLE_THREAD_MFLOP`);
* actions during collection come from the same forward pass (:meth:`FastMLPUpdate.sample_action`) instead of
  ``policy.predict``.

It depends on the policy and explicit values (:class:`UpdateSettings`, the replay buffer, the ``VecNormalize``
wrapper, the last observation), never on the model: ``DDPG.train`` and ``DDPG._sample_action`` pass them in.

**Same algorithm, same numbers to float tolerance.** The update is the reference's, term for term, but some kernels
differ (the fused Adam kernel instead of the single-tensor formula, ``lerp_`` instead of ``mul_``/``add``, a
transposed product), so the last bits of the results do: the tests check losses, parameters and optimizer state
after a dozen updates to within 1e-5 (measured: 3e-7), a whole ``learn()`` with several envs, and learning curves
over seeds. Earlier versions kept the reference's exact bits, at the price of those kernels.

The optimizers stay the user's ``actor.optimizer`` and ``critic.optimizer`` (``th.optim.Adam`` or ``AdamW``): their
``param_groups`` give the learning rate, betas, eps and weight decay at each call, their ``state`` holds the moments
(as views), so ``state_dict()``, saving and loading, and switching to the reference path at any time keep working.

:func:`unsupported_reason` (:mod:`~sb3_ddpg_ext.fast.support`) tells when this path cannot be used; ``DDPG.train``
then runs the reference update.
"""

from sb3_ddpg_ext.fast.sampler import Batch
from sb3_ddpg_ext.fast.support import unsupported_reason
from sb3_ddpg_ext.fast.update import SINGLE_THREAD_MFLOP, FastMLPUpdate, UpdateSettings, get_fast_update

__all__ = ["SINGLE_THREAD_MFLOP", "Batch", "FastMLPUpdate", "UpdateSettings", "get_fast_update", "unsupported_reason"]
