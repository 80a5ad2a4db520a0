"""Network building blocks shared by the algorithms."""
from __future__ import annotations

import torch
from torch import nn

from algorithms.config import ACTIVATIONS as ACTIVATION_NAMES

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "gelu": nn.GELU, "mish": nn.Mish}
assert tuple(ACTIVATIONS) == ACTIVATION_NAMES, "the config schemas offer exactly these activations"


def activation(name: str) -> type[nn.Module]:
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; valid: {', '.join(ACTIVATIONS)}")
    return ACTIVATIONS[name]


def mlp(in_dim: int, out_dim: int, hidden: list[int], act: str = "tanh") -> nn.Sequential:
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), activation(act)()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class GaussianMLP(nn.Module):
    """MLP mean with a state-independent learned log-std (init 0); mean layer zero-initialised
    (as in the authors' reference implementation)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: list[int], act: str = "tanh"):
        super().__init__()
        self.net = mlp(obs_dim, act_dim, hidden, act)
        nn.init.zeros_(self.net[-1].weight)
        nn.init.zeros_(self.net[-1].bias)
        self.log_std = nn.Parameter(torch.zeros(act_dim))

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        mean = self.net(obs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))

    def nll(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return -self.distribution(obs).log_prob(action).sum(-1).mean()

    def act(self, obs: torch.Tensor, deterministic: bool, generator: torch.Generator | None = None,
            noise: torch.Tensor | None = None):
        """The mean, or a sample with the given standard-normal `noise` (n, act) or, without
        it, noise drawn from `generator` (None: torch's global RNG)."""
        mean = self.net(obs)
        if deterministic:
            return mean
        if noise is None:  # drawn on the generator's (CPU) device and moved: same on any device
            noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype).to(mean.device)
        return mean + noise.to(mean.dtype) * self.log_std.exp()


def _weights(module: nn.Module) -> list[torch.Tensor]:
    return [p for p in module.parameters() if p.ndim >= 2]  # biases and log-std exempt


def elastic_net(module: nn.Module, l1: float, l2: float) -> torch.Tensor:
    """The penalty l1 * sum|W| + l2 * sum W^2 over the weight matrices (for logging)."""
    with torch.no_grad():
        return sum((l1 * w.abs().sum() + l2 * w.pow(2).sum() for w in _weights(module)),
                   torch.zeros(()))


@torch.no_grad()
def add_elastic_net_grad_(module: nn.Module, l1: float, l2: float) -> None:
    """Add the penalty's (sub)gradient l1 * sign(W) + 2 l2 W to the weights' gradients.

    Same optimisation problem as adding the penalty to the loss, without building it into the
    autograd graph (half the cost of a training step for a 3 x 512 MLP). Unlike the
    reference's constant terms, it really shrinks the weights."""
    ws = [w for w in _weights(module) if w.grad is not None]
    if not ws:
        return
    grads = [w.grad for w in ws]
    if l1:
        torch._foreach_add_(grads, torch._foreach_sign(ws), alpha=l1)
    if l2:
        torch._foreach_add_(grads, ws, alpha=2.0 * l2)
