"""The schema shared by BC and DAgger: the Gaussian MLP imitator's settings (torch-free, so a
command line is checked before torch loads). Values: conf/train/algo/<name>.yaml."""
from __future__ import annotations

from dataclasses import dataclass

from algorithms.config import ACTIVATIONS, AlgoConfig, AlgoConfigError, setting

OBSNORM_MODES = ("none", "expertdata")  # `algorithms.common.normalizers.Normalizer`'s modes


@dataclass
class GaussianImitatorConfig(AlgoConfig):
    batch_size: int = setting("transitions per minibatch")
    lr: float = setting("Adam learning rate")
    hidden: list[int] = setting("widths of the MLP's hidden layers")
    activation: str = setting("hidden-layer activation: tanh | relu | ...")
    obsnorm: str = setting("observation normaliser: expertdata (fit on the expert data) | none")
    l1: float = setting("L1 weight penalty (elastic net)")
    l2: float = setting("L2 weight penalty (elastic net)")
    deterministic_eval: bool = setting("act with the mean action (true) or sample it (false)")

    def validate(self) -> None:
        self.need_positive("batch_size", "lr", "hidden")
        self.need_choice("activation", list(ACTIVATIONS))
        self.need_choice("obsnorm", OBSNORM_MODES)
        for k in ("l1", "l2"):
            if getattr(self, k) < 0:
                raise AlgoConfigError(f"algo.{k}={getattr(self, k)} must be >= 0")
