"""Observation normalisation fitted on the expert data (`expertdata`) or the identity (`none`)."""
from __future__ import annotations

import torch
from torch import nn

MODES = ("none", "expertdata")


class Normalizer(nn.Module):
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
