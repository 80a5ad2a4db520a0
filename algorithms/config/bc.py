"""Behavioural cloning's settings: the schema (types, one-line descriptions, `validate()`),
torch-free so that a command line is checked before torch loads. The values live in
conf/train/algo/bc.yaml and conf/train/budget/<budget>/bc.yaml."""
from __future__ import annotations

from dataclasses import dataclass

from algorithms.config import config_for, setting
from algorithms.config.gaussian import GaussianImitatorConfig


@config_for("bc")
@dataclass
class BCConfig(GaussianImitatorConfig):
    iterations: int = setting("gradient steps (one minibatch each)", length=True)
    log_every: int = setting("gradient steps between training logs")

    def validate(self) -> None:
        super().validate()
        self.need_positive("iterations", "log_every")
