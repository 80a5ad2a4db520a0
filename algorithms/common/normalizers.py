"""Normalisers fitted on the expert data: z-score (`Normalizer`, BC/DAgger's `obsnorm`) and
min-max to [-1, 1] (`MinMax`, ACT and Diffusion Policy, as in the authors' reference
implementation). Both are modules with
buffers, so they follow the networks to the device and into checkpoints."""
from __future__ import annotations

import torch
from torch import nn

from algorithms.config.gaussian import OBSNORM_MODES


class Normalizer(nn.Module):
    """(x - mean) / std with the expert data's statistics (`expertdata`) or the identity."""

    def __init__(self, dim: int, mode: str = "expertdata", eps: float = 1e-6):
        super().__init__()
        if mode not in OBSNORM_MODES:
            raise ValueError(f"unknown obsnorm {mode!r}; valid: {', '.join(OBSNORM_MODES)}")
        self.mode = mode
        self.eps = eps
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def fit(self, x: torch.Tensor) -> "Normalizer":
        if self.mode == "expertdata":
            self.mean.copy_(x.mean(0))
            self.std.copy_(x.std(0).clamp_min(self.eps))
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


class MinMax(nn.Module):
    """2 (x - lo) / (hi - lo) - 1 per dimension, and its inverse."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("lo", torch.zeros(dim))
        self.register_buffer("hi", torch.ones(dim))

    def fit(self, x: torch.Tensor) -> "MinMax":
        self.lo.copy_(x.min(0).values)
        self.hi.copy_(x.max(0).values)
        return self

    def forward(self, x):
        span = (self.hi - self.lo).clamp_min(1e-6)
        return 2 * (x - self.lo) / span - 1

    def inverse(self, y):
        span = (self.hi - self.lo).clamp_min(1e-6)
        return (y + 1) / 2 * span + self.lo


class RunningNorm(nn.Module):
    """(x - mean) / std with statistics accumulated over every batch seen (Chan et al.'s
    parallel update of count, mean and M2): GAIL's observation, discriminator-input and
    value-target standardisers. `fit` restarts from one batch (e.g. the expert data)."""

    def __init__(self, dim: int, eps: float = 1e-6):
        super().__init__()
        self.eps = eps
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("m2", torch.zeros(dim, dtype=torch.float64))

    @property
    def std(self) -> torch.Tensor:
        var = self.m2 / self.count.clamp_min(1.0)
        return var.sqrt().clamp_min(self.eps).float()

    def fit(self, x: torch.Tensor) -> "RunningNorm":
        self.count.zero_()
        self.mean.zero_()
        self.m2.zero_()
        return self.update(x)

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> "RunningNorm":
        x = x.reshape(-1, self.mean.shape[0]).to(self.mean.device, torch.float64)
        n = float(x.shape[0])
        if n == 0:
            return self
        mean_b = x.mean(0)
        m2_b = ((x - mean_b) ** 2).sum(0)
        total = self.count + n
        delta = mean_b - self.mean
        self.mean += delta * n / total
        self.m2 += m2_b + delta ** 2 * self.count * n / total
        self.count.fill_(float(total))
        return self

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean.float()) / self.std

    def inverse(self, y: torch.Tensor) -> torch.Tensor:
        return y * self.std + self.mean.float()
