"""Normalisers fitted on the expert data: z-score (`Normalizer`, BC/DAgger's `obsnorm`) and
min-max to [-1, 1] (`MinMax`, ACT and Diffusion Policy, ref §6.5-6.6). Both are modules with
buffers, so they follow the networks to the device and into checkpoints."""
from __future__ import annotations

import torch
from torch import nn

MODES = ("none", "expertdata")


class Normalizer(nn.Module):
    """(x - mean) / std with the expert data's statistics (`expertdata`) or the identity."""

    def __init__(self, dim: int, mode: str = "expertdata", eps: float = 1e-6):
        super().__init__()
        if mode not in MODES:
            raise ValueError(f"unknown obsnorm {mode!r}; valid: {', '.join(MODES)}")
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
