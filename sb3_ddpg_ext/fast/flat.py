"""
Flat parameters, gradients and Adam state: each network's tensors as views of a few flat buffers.

Every ``nn.Parameter`` of a network becomes a view of one flat tensor, ``p.grad`` a view of a flat gradient buffer,
and the optimizer's ``exp_avg``/``exp_avg_sq``/``step`` entries views of flat state buffers, so that Adam runs as one
call of PyTorch's fused kernel per network and each soft update as one ``lerp_``.
"""

from __future__ import annotations

import functools
import operator

import torch as th
from torch import nn

_GRAD = operator.attrgetter("grad")
_EXP_AVG = operator.methodcaller("get", "exp_avg")  # an entry without one reads as None, not as a KeyError
# Each view starts on a 64-byte boundary, as PyTorch's CPU allocator aligns every tensor (vector loads like it)
_ALIGN = 16


def _views(flat: th.Tensor, like: list[th.Tensor]) -> list[th.Tensor]:
    """Views of ``flat`` shaped as the tensors ``like``, each at an aligned offset (see :func:`_flat_size`)."""
    views, offset = [], 0
    for t in like:
        views.append(flat[offset : offset + t.numel()].view_as(t))
        offset += -(-t.numel() // _ALIGN) * _ALIGN
    return views


def _flat_size(like: list[th.Tensor]) -> int:
    return sum(-(-t.numel() // _ALIGN) * _ALIGN for t in like)


class FlatNet:
    """
    A network whose parameters (and, if it has an optimizer, gradients and Adam state) live in flat buffers.

    The padding between views stays zero: zero gradient, zero moments, zero parameter through every update.

    :param module: the actor, critic or a target network
    :param optimizer: its optimizer (None for a target network)
    """

    def __init__(self, module: nn.Module, optimizer: th.optim.Optimizer | None) -> None:
        self.module = module
        self.optimizer = optimizer
        # In the optimizer's order (the same set as the module's, see unsupported_reason)
        self.params = list(module.parameters()) if optimizer is None else list(optimizer.param_groups[0]["params"])
        self.flat = th.zeros(_flat_size(self.params))
        for p, view in zip(self.params, _views(self.flat, self.params)):
            view.copy_(p.detach())
            p.data = view
        self.ptrs = [p.data_ptr() for p in self.params]
        if optimizer is None:
            return
        self.grad = th.zeros_like(self.flat)
        self.grads = _views(self.grad, self.params)
        for p, view in zip(self.params, self.grads):
            p.grad = view
        # Adam's moments and step counts as views of flat buffers, starting from any state the optimizer holds
        self.exp_avg, self.exp_avg_sq = th.zeros_like(self.flat), th.zeros_like(self.flat)
        self.steps = th.zeros(len(self.params))
        self.step = self.steps[0]  # a view: every parameter has the same step count (see unsupported_reason)
        exp_avgs, exp_avg_sqs = _views(self.exp_avg, self.params), _views(self.exp_avg_sq, self.params)
        for i, p in enumerate(self.params):
            old = optimizer.state.get(p, {})
            if "exp_avg" in old:
                exp_avgs[i].copy_(old["exp_avg"])
                exp_avg_sqs[i].copy_(old["exp_avg_sq"])
                self.steps[i] = float(old["step"])
            optimizer.state[p] = {"step": self.steps[i], "exp_avg": exp_avgs[i], "exp_avg_sq": exp_avg_sqs[i]}
        self.state = optimizer.state
        # The state's entries in its own order, for in_sync (which then needs no lookups keyed by tensors)
        self.entries = list(optimizer.state.values())
        self.entry_exp_avgs = list(map(_EXP_AVG, self.entries))

    def params_in_place(self) -> bool:
        """Whether every parameter is still its view of the flat buffer (``.to()`` or ``p.data = ...`` replace it)."""
        return list(map(th.Tensor.data_ptr, self.params)) == self.ptrs

    def in_sync(self) -> bool:
        """Whether parameters and optimizer still use the flat buffers (``load``, ``.to()``, ``zero_grad`` break it)."""
        # Called before every train(): map() and operator.is_ keep these per-parameter checks cheap
        if not self.params_in_place():
            return False
        if self.optimizer is None:
            return True
        trained, state = self.optimizer.param_groups[0]["params"], self.optimizer.state
        return (
            len(trained) == len(self.params)
            and all(map(operator.is_, trained, self.params))
            and all(map(operator.is_, map(_GRAD, self.params), self.grads))
            # load_state_dict() replaces the whole state; an entry or its moments may be replaced one by one
            and state is self.state
            and len(state) == len(self.entries)
            and all(map(operator.is_, state.values(), self.entries))
            and all(map(operator.is_, map(_EXP_AVG, self.entries), self.entry_exp_avgs))
        )

    def clip_grad_norm(self, max_norm: float) -> None:
        """``th.nn.utils.clip_grad_norm_(params, max_norm)``: one norm over the flat gradient (its padding is zero)."""
        total_norm = th.linalg.vector_norm(self.grad)
        self.grad.mul_(th.clamp(max_norm / (total_norm + 1e-6), max=1.0))

    def adam_step(self) -> None:
        """
        One step of the network's Adam/AdamW with its current hyperparameters, run once on the flat buffers.

        PyTorch's fused CPU kernel (``torch._fused_adam_``/``_fused_adamw_``, what ``Adam(fused=True)`` runs) does it
        in one pass over the buffers, whichever variant the user's optimizer was built with: the single-tensor and
        foreach formulas compute the same update in separate passes (sqrt, division, ...), which cost several times
        more than the arithmetic on large nets. Where the kernel is missing (torch < 2.4 has it only on CUDA), the
        single-tensor formula runs on the flat buffers instead.
        """
        assert self.optimizer is not None  # only the actor and critic, which have one, take Adam steps
        group = self.optimizer.param_groups[0]
        lr, (beta1, beta2), eps, weight_decay = group["lr"], group["betas"], group["eps"], group["weight_decay"]
        decoupled = group.get("decoupled_weight_decay", False) or isinstance(self.optimizer, th.optim.AdamW)
        self.steps.add_(1)
        if fused_adam_on_cpu():
            fused = th._fused_adamw_ if decoupled else th._fused_adam_
            fused(
                [self.flat],
                [self.grad],
                [self.exp_avg],
                [self.exp_avg_sq],
                [],
                [self.step],
                amsgrad=False,
                lr=lr,
                beta1=beta1,
                beta2=beta2,
                weight_decay=weight_decay,
                eps=eps,
                maximize=False,
                grad_scale=None,
                found_inf=None,
            )
            return
        # torch.optim.adam._single_tensor_adam's formula
        grad = self.grad
        if weight_decay != 0:
            if decoupled:
                self.flat.mul_(1 - lr * weight_decay)
            else:
                grad = grad.add(self.flat, alpha=weight_decay)
        self.exp_avg.lerp_(grad, 1 - beta1)
        self.exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
        step = self.step.item()
        step_size = lr / (1 - beta1**step)
        denom = (self.exp_avg_sq.sqrt() / (1 - beta2**step) ** 0.5).add_(eps)
        self.flat.addcdiv_(self.exp_avg, denom, value=-step_size)

    def soft_update_from(self, source: FlatNet, tau: float) -> None:
        """SB3's ``polyak_update(source, self, tau)``, ``target = (1 - tau) * target + tau * source``, in one pass."""
        self.flat.lerp_(source.flat, tau)


@functools.cache
def fused_adam_on_cpu() -> bool:
    """Whether this torch build has the fused Adam kernel for CPU tensors (torch >= 2.4)."""
    param, grad, state = th.zeros(1), th.ones(1), [th.zeros(1), th.zeros(1), th.ones(())]
    try:
        th._fused_adam_(
            [param], [grad], [state[0]], [state[1]], [], [state[2]], amsgrad=False, lr=1e-3, beta1=0.9,
            beta2=0.999, weight_decay=0.0, eps=1e-8, maximize=False, grad_scale=None, found_inf=None,
        )  # fmt: skip
    except (RuntimeError, NotImplementedError, AttributeError):
        return False
    return bool(param.item() < 0)  # one step against a positive gradient
