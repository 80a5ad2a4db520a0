"""Diffusion Policy's settings: the schema (types, one-line descriptions, `validate()`),
torch-free so that a command line is checked before torch loads. The values live in
conf/train/algo/diffusion.yaml and conf/train/budget/<budget>/diffusion.yaml."""
from __future__ import annotations

from dataclasses import dataclass

from algorithms.config import AlgoConfigError, config_for, setting
from algorithms.config.chunked import ChunkedConfig


@config_for("diffusion")
@dataclass
class DiffusionConfig(ChunkedConfig):
    warmup_steps: int = setting("linear learning-rate warm-up steps (then cosine decay)")
    down_dims: list[int] = setting("channels of the U-Net's down-sampling stages")
    kernel: int = setting("1-D convolution kernel size")
    groups: int = setting("GroupNorm groups")
    step_dim: int = setting("size of the diffusion-step embedding")
    diffusion_steps: int = setting("training noise levels (DDPM steps)")
    beta_schedule: str = setting("noise schedule (diffusers' names)")
    inference: str = setting("ddpm (all diffusion_steps) | ddim (inference_steps)")
    inference_steps: int = setting("DDIM steps at acting time")
    ddim_eta: float = setting("DDIM's step noise: 0 deterministic, 1 the DDPM posterior's on the "
                              "strided steps")
    ema_decay: float = setting("decay of the weights' exponential moving average")

    def validate(self) -> None:
        super().validate()
        self.need_positive("down_dims", "kernel", "groups", "step_dim", "diffusion_steps")
        factor = 2 ** (len(self.down_dims) - 1)
        if self.pred_horizon % factor:
            raise AlgoConfigError(
                f"algo.pred_horizon={self.pred_horizon} is not divisible by 2^(len(algo.down_dims)-1)"
                f"={factor}: the U-Net's down-sampling must divide the horizon (change "
                f"algo.down_dims or algo.pred_horizon)")
        if any(d % self.groups for d in self.down_dims):
            raise AlgoConfigError(f"algo.down_dims={self.down_dims}: every width must be divisible "
                                  f"by algo.groups={self.groups} (GroupNorm)")
        self.need_choice("inference", ("ddpm", "ddim"))
        self.need_choice("beta_schedule", ("squaredcos_cap_v2", "linear", "scaled_linear"))
        if not 1 <= self.inference_steps <= self.diffusion_steps:
            raise AlgoConfigError(f"algo.inference_steps={self.inference_steps} must be in "
                                  f"[1, algo.diffusion_steps={self.diffusion_steps}]")
        self.need_range("ema_decay", 0.0, 1.0)
        self.need_range("ddim_eta", 0.0, 1.0)
        if self.warmup_steps < 0:
            raise AlgoConfigError(f"algo.warmup_steps={self.warmup_steps} must be >= 0")
