"""DAgger's settings: the schema (types, one-line descriptions, `validate()`),
torch-free so that a command line is checked before torch loads. The values live in
conf/train/algo/dagger.yaml and conf/train/budget/<budget>/dagger.yaml."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from algorithms.config import AlgoConfigError, config_for, setting
from algorithms.config.gaussian import GaussianImitatorConfig


@config_for("dagger")
@dataclass
class DAggerConfig(GaussianImitatorConfig):
    learns_from_demos: ClassVar[bool] = False  # labels come from the expert oracle on visited states

    rounds: int = setting("collect-and-refit rounds", length=True)
    max_updates_per_round: int | None = setting("cap on refit minibatches per round; null: none",
                                                length=True)
    rollouts_per_round: int = setting("beta-mixed training rollouts collected per round")
    epochs: int = setting("refit passes over the aggregate per round")
    workers: int = setting("collector processes, one batched env each (1: this process)")
    beta0: float = setting("share of expert actions in the first round's mixture")
    beta_decay: float = setting("beta of round r = beta0 * beta_decay^r")

    def validate(self) -> None:
        super().validate()
        self.need_positive("rounds", "rollouts_per_round", "epochs", "workers")
        if self.rollouts_per_round % self.workers:
            raise AlgoConfigError(
                f"algo.rollouts_per_round={self.rollouts_per_round} must be a multiple of "
                f"algo.workers={self.workers} (each process steps the same number of rollouts)")
        if self.max_updates_per_round is not None:
            self.need_positive("max_updates_per_round")
        self.need_range("beta0", 0.0, 1.0)
        self.need_range("beta_decay", 0.0, 1.0, lo_open=True)
