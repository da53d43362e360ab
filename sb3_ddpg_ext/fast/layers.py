"""
The MLPs of actor and critic as lists of dense layers, and their forward and backward passes written out.

Each step is what PyTorch's modules and autograd run for ``nn.Linear``, ``ReLU``, ``Tanh`` and ``th.cat``, on the
parameters themselves (views of the flat buffers of :mod:`sb3_ddpg_ext.fast.flat`), without an autograd graph.
"""

from __future__ import annotations

import torch as th
from stable_baselines3.common.preprocessing import get_action_dim
from torch import nn

from sb3_ddpg_ext.policies import Actor, Critic

_ACTIVATIONS: dict[type[nn.Module], str] = {nn.ReLU: "relu", nn.Tanh: "tanh"}
# The backward formulas autograd itself uses for relu and tanh, taking the layer's output
_threshold_backward = th.ops.aten.threshold_backward.grad_input
_tanh_backward = th.ops.aten.tanh_backward.grad_input
# Up to this many inputs, a layer's weight gradient is computed as the transposed product (see mlp_backward)
_NARROW = 16


def mlp_layers(modules: list[nn.Module]) -> list[tuple[nn.Linear, str | None]] | None:
    """``[(linear, activation name or None), ...]`` for ``Linear [act] Linear [act] ...``; None for anything else."""
    layers: list[tuple[nn.Linear, str | None]] = []
    for module in modules:
        if module._forward_hooks or module._forward_pre_hooks:
            return None
        if type(module) is nn.Linear and module.bias is not None:
            layers.append((module, None))
        elif type(module) in _ACTIVATIONS and layers and layers[-1][1] is None:
            layers[-1] = (layers[-1][0], _ACTIVATIONS[type(module)])
        else:
            return None
    return layers


class Dense:
    """
    One ``nn.Linear`` (and its activation) seen through views of the flat buffers.

    The first ``hidden_in`` input columns come from the layer below, the others (in the critic's layer where the
    action joins) are the action's.
    """

    __slots__ = (
        "action_weight",
        "activation",
        "bias",
        "grad_bias",
        "grad_weight",
        "hidden_in",
        "narrow_in",
        "weight",
        "weight_t",
    )

    def __init__(self, linear: nn.Linear, activation: str | None, action_dim: int = 0) -> None:
        self.weight = linear.weight.detach()  # shares the flat buffer, like the parameter itself
        self.weight_t = self.weight.t()
        self.bias = linear.bias.detach()
        self.grad_weight = linear.weight.grad  # views of the flat gradient (None for a target network)
        self.grad_bias = linear.bias.grad
        self.activation = activation
        self.hidden_in = self.weight.shape[1] - action_dim
        self.action_weight = self.weight[:, self.hidden_in :]  # the columns that multiply the action
        # A layer with a handful of inputs (an observation, the action): its weight gradient has a narrow dimension
        self.narrow_in = self.weight.shape[1] <= _NARROW


def actor_layers(actor: Actor) -> list[Dense]:
    """The actor's layers (build them after the flat buffers, so that they view those)."""
    layers = mlp_layers(list(actor.mu))
    assert layers is not None  # unsupported_reason checked the actor is an MLP
    return [Dense(linear, act) for linear, act in layers]


def critic_layers(critic: Critic, index: int = 0) -> tuple[list[Dense], int]:
    """The layers of the critic's Q-network ``index`` and the index of the one whose input includes the action."""
    obs_net, q_net = critic.q_networks[index]
    before = mlp_layers(list(obs_net)) or []
    after = mlp_layers(list(q_net)) or []
    action_dim = get_action_dim(critic.action_space)  # flattened: Box actions may have several dimensions
    layers = [Dense(linear, act) for linear, act in before]
    layers += [Dense(linear, act, action_dim if i == 0 else 0) for i, (linear, act) in enumerate(after)]
    return layers, len(before)


def mlp_forward(
    layers: list[Dense],
    x: th.Tensor,
    action: th.Tensor | None = None,
    join: int = -1,
    inputs: list[th.Tensor] | None = None,
    outputs: list[th.Tensor] | None = None,
) -> th.Tensor:
    """
    Forward pass of an MLP, as its modules compute it; ``action`` joins the input of layer ``join`` (the critic).

    :param inputs: if given, receives each layer's input (for the weight gradients)
    :param outputs: if given, receives each layer's output after its activation (for the backward pass)
    :return: the network's output
    """
    h = x
    for i, layer in enumerate(layers):
        if i == join:
            assert action is not None  # a join layer is only ever given with the action
            h = th.cat([h, action], dim=1)
        if inputs is not None:
            inputs.append(h)
        h = th.addmm(layer.bias, h, layer.weight_t)  # F.linear on a batch
        if layer.activation == "relu":
            h = h.relu_()
        elif layer.activation == "tanh":
            h = h.tanh_()
        if outputs is not None:
            outputs.append(h)
    return h


def mlp_backward(
    layers: list[Dense],
    outputs: list[th.Tensor],
    grad: th.Tensor,
    inputs: list[th.Tensor] | None = None,
    join: int = -1,
    to_action: bool = False,
) -> th.Tensor | None:
    """
    Backward pass of an MLP from ``grad``, the gradient of the loss with respect to its output.

    Each step is what autograd runs for ``F.linear`` (``AddmmBackward0``: weight gradient ``grad.T @ input``, bias
    gradient ``grad.sum(0)``, input gradient ``grad @ weight``), ``ReLU`` and ``Tanh`` (``threshold_backward``,
    ``tanh_backward`` of the output) and ``th.cat`` (slices of the joint input's gradient).

    :param outputs: each layer's output after its activation, from :func:`mlp_forward`
    :param inputs: if given, each layer's input: every layer's weight and bias gradients are then written into its
        ``grad_weight`` and ``grad_bias`` (the critic's and the actor's own steps)
    :param join: the layer whose input includes the action (critic), -1 for none
    :param to_action: stop at layer ``join`` and return the gradient with respect to the action (the actor's loss
        going through the critic), computing no weight gradient
    :return: the gradient with respect to the action, if asked for
    """
    stop = join if to_action else 0
    for i in range(len(layers) - 1, stop - 1, -1):
        layer = layers[i]
        # In place: grad is this function's own intermediate (or the caller's, which it does not reuse)
        if layer.activation == "relu":
            grad = _threshold_backward(grad, outputs[i], 0, grad_input=grad)
        elif layer.activation == "tanh":
            grad = _tanh_backward(grad, outputs[i], grad_input=grad)
        if inputs is not None:
            assert layer.grad_weight is not None  # given inputs, these are the actor's or critic's own layers
            if layer.narrow_in:
                # (input.T @ grad).T: MKL's kernels for a product with a narrow *result* (out x 3) are several
                # times slower than for the transposed one (3 x out)
                layer.grad_weight.copy_(th.mm(inputs[i].t(), grad).t())
            else:
                th.mm(grad.t(), inputs[i], out=layer.grad_weight)
            th.sum(grad, dim=0, out=layer.grad_bias)
        if i == join and to_action:  # the gradient of th.cat([hidden, action]) with respect to the action only
            return grad.mm(layer.action_weight)
        if i > stop:  # the first layer's input (observation features) needs no gradient
            # a layer with one output (Q): an outer product, cheaper as a broadcast than as a GEMM with k = 1
            grad = grad * layer.weight if layer.weight.shape[0] == 1 else grad.mm(layer.weight)
            if i == join:  # the gradient of th.cat([hidden, action]) splits into its parts
                grad = grad[:, : layer.hidden_in]
    return None
