"""Implicit BC's settings: the schema (types, one-line descriptions, `validate()`),
torch-free so that a command line is checked before torch loads. The values live in
conf/train/algo/ibc.yaml and conf/train/budget/<budget>/ibc.yaml."""
from __future__ import annotations

from dataclasses import dataclass

from algorithms.config import ACTIVATIONS, AlgoConfig, AlgoConfigError, config_for, setting


@config_for("ibc")
@dataclass
class IBCConfig(AlgoConfig):
    iterations: int = setting("gradient steps (one minibatch each)", length=True)
    batch_size: int = setting("expert transitions per minibatch")
    lr: float = setting("Adam learning rate")
    lr_decay: float = setting("lr x lr_decay every lr_decay_steps (continuous)")
    lr_decay_steps: int = setting("gradient steps per lr_decay factor")
    depth: int = setting("dense layers in the ResNet pre-activation trunk")
    width: int = setting("width of the trunk's layers")
    activation: str = setting("trunk activation")
    dropout: float = setting("dropout rate in the trunk")
    obs_history: int = setting("observations the energy sees: [o_{t-1}, o_t] for 2")
    counter_examples: int = setting("Langevin negatives per expert action")
    langevin_steps: int = setting("Langevin chain length, for the counter-examples and for acting")
    langevin_step_init: float = setting("Langevin step size at the chain's start")
    langevin_step_final: float = setting("Langevin step size at the chain's end")
    langevin_power: float = setting("polynomial decay of the step size")
    langevin_delta_clip: float = setting("per-step clip of each action coordinate's move")
    langevin_noise: float = setting("scale of the Langevin noise")
    uniform_margin: float = setting("sampling box: the data's action range +- this share")
    grad_penalty_weight: float = setting("weight of the energy's gradient penalty (0: off)")
    grad_penalty_margin: float = setting("gradient norm above which the penalty applies")
    inference_samples: int = setting("uniform samples per decision at acting time")
    inference_langevin_steps: int | None = setting(
        "acting chain length when it differs from training's (experiments); null: langevin_steps")
    temperature: float = setting("InfoNCE softmax temperature")
    log_every: int = setting("gradient steps between training logs")

    @property
    def acting_chain_steps(self) -> int:
        """One chain length for training's negatives and for acting, as the reference has it:
        a model trained against short chains' negatives meets, when acting, actions that
        training never pushed up."""
        if self.inference_langevin_steps is None:
            return self.langevin_steps
        return self.inference_langevin_steps

    def validate(self) -> None:
        self.need_positive("iterations", "batch_size", "lr", "lr_decay_steps", "depth", "width",
                           "obs_history", "counter_examples", "langevin_steps",
                           "langevin_step_init", "langevin_step_final", "langevin_power",
                           "langevin_delta_clip", "inference_samples", "temperature",
                           "log_every")
        if self.inference_langevin_steps is not None:
            self.need_positive("inference_langevin_steps")
        self.need_range("lr_decay", 0.0, 1.0, lo_open=True)
        self.need_choice("activation", list(ACTIVATIONS))
        self.need_range("dropout", 0.0, 1.0, hi_open=True)
        for k in ("langevin_noise", "uniform_margin", "grad_penalty_weight", "grad_penalty_margin"):
            if getattr(self, k) < 0:
                raise AlgoConfigError(f"algo.{k}={getattr(self, k)} must be >= 0")
        if self.langevin_step_final > self.langevin_step_init:
            raise AlgoConfigError(
                f"algo.langevin_step_final={self.langevin_step_final} must be <= "
                f"algo.langevin_step_init={self.langevin_step_init} (the step size decays)")
