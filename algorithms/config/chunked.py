"""The schema shared by ACT and Diffusion Policy: epochs over windowed expert data and the
chunk horizons (torch-free, so a command line is checked before torch loads). Values:
conf/train/algo/<name>.yaml and conf/train/budget/<budget>/<name>.yaml."""
from __future__ import annotations

from dataclasses import dataclass

from algorithms.config import AlgoConfig, AlgoConfigError, setting


def check_horizons(obs_horizon: int, action_horizon: int, pred_horizon: int, prefix="algo") -> None:
    """The executed rows H-1 .. H-2+A of a predicted chunk must lie inside it (H, A, P the
    observation, action and prediction horizons)."""
    if obs_horizon < 1:
        raise ValueError(f"{prefix}.obs_horizon={obs_horizon} must be >= 1")
    if action_horizon < 1:
        raise ValueError(f"{prefix}.action_horizon={action_horizon} must be >= 1")
    if obs_horizon - 1 + action_horizon > pred_horizon:
        raise ValueError(
            f"{prefix}.action_horizon={action_horizon} does not fit: the executed rows "
            f"obs_horizon-1 .. obs_horizon-2+action_horizon must lie inside pred_horizon="
            f"{pred_horizon} (need obs_horizon - 1 + action_horizon <= pred_horizon)")


@dataclass
class ChunkedConfig(AlgoConfig):
    epochs: int = setting("passes over the training windows", length=True)
    max_batches_per_epoch: int | None = setting("cap on minibatches per epoch; null: full passes",
                                                length=True)
    batch_size: int = setting("windows per minibatch")
    lr: float = setting("AdamW learning rate")
    weight_decay: float = setting("AdamW weight decay")
    obs_horizon: int = setting("observations the policy sees (the latest last)")
    action_horizon: int = setting("actions of a predicted chunk executed before predicting again")
    pred_horizon: int = setting("actions predicted per chunk")

    def validate(self) -> None:
        self.need_positive("epochs", "batch_size", "lr", "pred_horizon")
        if self.max_batches_per_epoch is not None:
            self.need_positive("max_batches_per_epoch")
        if self.weight_decay < 0:
            raise AlgoConfigError(f"algo.weight_decay={self.weight_decay} must be >= 0")
        try:
            check_horizons(self.obs_horizon, self.action_horizon, self.pred_horizon)
        except ValueError as err:
            raise AlgoConfigError(str(err)) from err
