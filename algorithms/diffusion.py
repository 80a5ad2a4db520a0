"""Diffusion Policy (paper §III-F; ref §6.6).

A 1-D temporal U-Net denoises an action chunk (P x 18), conditioned through FiLM on
[diffusion-step embedding, observation window]. Training: DDPM with 100 steps
(`squaredcos_cap_v2` betas), epsilon prediction, MSE on the noise; AdamW with a cosine
schedule and linear warm-up; an EMA of the weights is kept *apart* from the training weights
and is what evaluation uses (the reference copied it over the training net, ref §8.20).
Inference: DDPM with all 100 steps (default) or DDIM with `inference_steps` steps.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import torch
from torch import nn

from algorithms.common.base import AlgoConfigError, register
from algorithms.common.chunked_policy import ChunkedConfig, ChunkedImitator


class StepEmbedding(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim
        self.mlp = nn.Sequential(nn.Linear(dim, 4 * dim), nn.Mish(), nn.Linear(4 * dim, dim))

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freq = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / (half - 1))
        arg = t.float().unsqueeze(1) * freq.unsqueeze(0)
        return self.mlp(torch.cat([arg.sin(), arg.cos()], dim=-1))


def conv_block(cin: int, cout: int, kernel: int, groups: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv1d(cin, cout, kernel, padding=kernel // 2), nn.GroupNorm(groups, cout),
                         nn.Mish())


class FiLMResBlock(nn.Module):
    """Two conv blocks; the condition sets a per-channel scale and bias in between."""

    def __init__(self, cin: int, cout: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.c1 = conv_block(cin, cout, kernel, groups)
        self.c2 = conv_block(cout, cout, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * cout))
        self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x, cond):
        h = self.c1(x)
        scale, bias = self.film(cond).unsqueeze(-1).chunk(2, dim=1)
        return self.c2(scale * h + bias) + self.skip(x)


class ConditionalUNet1D(nn.Module):
    def __init__(self, act_dim: int, cond_dim: int, down_dims: list[int], kernel: int, groups: int,
                 step_dim: int, horizon: int):
        super().__init__()
        if horizon % 2 ** (len(down_dims) - 1):
            raise ValueError(f"horizon {horizon} is not divisible by 2^(len(down_dims)-1)")
        self.step = StepEmbedding(step_dim)
        c = step_dim + cond_dim
        dims = [act_dim] + list(down_dims)
        pairs = list(zip(dims[:-1], dims[1:]))
        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(pairs):
            last = i == len(pairs) - 1
            self.down.append(nn.ModuleList([
                FiLMResBlock(a, b, c, kernel, groups), FiLMResBlock(b, b, c, kernel, groups),
                nn.Conv1d(b, b, 3, 2, 1) if not last else nn.Identity()]))
        mid = dims[-1]
        self.mid = nn.ModuleList([FiLMResBlock(mid, mid, c, kernel, groups) for _ in range(2)])
        self.up = nn.ModuleList()
        for a, b in reversed(pairs[1:]):
            self.up.append(nn.ModuleList([
                FiLMResBlock(2 * b, a, c, kernel, groups), FiLMResBlock(a, a, c, kernel, groups),
                nn.ConvTranspose1d(a, a, 4, 2, 1)]))
        self.final = nn.Sequential(conv_block(down_dims[0], down_dims[0], kernel, groups),
                                   nn.Conv1d(down_dims[0], act_dim, 1))

    def forward(self, x: torch.Tensor, t: torch.Tensor, obs_flat: torch.Tensor) -> torch.Tensor:
        """x: (B, P, act), t: (B,), obs_flat: (B, H * obs) -> predicted noise (B, P, act)."""
        cond = torch.cat([self.step(t), obs_flat], dim=-1)
        h = x.transpose(1, 2)
        skips = []
        for r1, r2, down in self.down:
            h = r2(r1(h, cond), cond)
            skips.append(h)
            h = down(h)
        for m in self.mid:
            h = m(h, cond)
        for r1, r2, up in self.up:
            h = r2(r1(torch.cat([h, skips.pop()], dim=1), cond), cond)
            h = up(h)
        return self.final(h).transpose(1, 2)


@dataclass
class DiffusionConfig(ChunkedConfig):
    name: str = "diffusion"
    epochs: int = 50
    batch_size: int = 512
    lr: float = 1.0e-4
    weight_decay: float = 1.0e-6
    warmup_steps: int = 500
    down_dims: list[int] = field(default_factory=lambda: [256, 512, 1024])
    kernel: int = 5
    groups: int = 8
    step_dim: int = 256
    diffusion_steps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    inference: str = "ddpm"       # ddpm (all diffusion_steps) | ddim (inference_steps)
    inference_steps: int = 10
    ema_decay: float = 0.9999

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
        if self.warmup_steps < 0:
            raise AlgoConfigError(f"algo.warmup_steps={self.warmup_steps} must be >= 0")


@register
class DiffusionPolicy(ChunkedImitator):
    name = "diffusion"
    Config = DiffusionConfig

    def __init__(self, cfg: DiffusionConfig, ctx):
        super().__init__(cfg, ctx)
        from diffusers import DDIMScheduler, DDPMScheduler
        from diffusers.optimization import get_cosine_schedule_with_warmup
        from diffusers.training_utils import EMAModel

        self.model = ConditionalUNet1D(ctx.act_dim, ctx.obs_dim * cfg.obs_horizon, list(cfg.down_dims),
                                       cfg.kernel, cfg.groups, cfg.step_dim,
                                       cfg.pred_horizon).to(self.device)
        sched = dict(num_train_timesteps=cfg.diffusion_steps, beta_schedule=cfg.beta_schedule,
                     clip_sample=True, prediction_type="epsilon")
        self.noise_sched = DDPMScheduler(**sched)
        self.infer_sched = (DDPMScheduler(**sched) if cfg.inference == "ddpm"
                            else DDIMScheduler(**sched))
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        total = max(1, self.batches_per_epoch() * int(cfg.epochs))
        self.lr_sched = get_cosine_schedule_with_warmup(self.opt, cfg.warmup_steps, total)
        self.ema = EMAModel(self.model.parameters(), decay=cfg.ema_decay)
        self.ema_model = copy.deepcopy(self.model).requires_grad_(False)

    def loss(self, obs_w, chunk):
        b = chunk.shape[0]
        noise = self.randn(chunk.shape, self.gen)
        t = torch.randint(0, self.cfg.diffusion_steps, (b,), generator=self.gen).to(self.device)
        noisy = self.noise_sched.add_noise(chunk, noise, t)
        return nn.functional.mse_loss(self.model(noisy, t, obs_w.flatten(1)), noise)

    def after_update(self) -> None:
        self.lr_sched.step()
        self.ema.step(self.model.parameters())

    def sync_ema(self) -> None:
        """Copy the EMA weights into the separate evaluation network (training weights untouched)."""
        self.ema.copy_to(self.ema_model.parameters())

    def reset_episodes(self, n: int, seed: int = 0) -> None:
        super().reset_episodes(n, seed)
        self.sync_ema()  # once per set of episodes: every chunk of it uses the current EMA

    def predict(self, obs_w):
        cond = obs_w.flatten(1)
        x = self.randn((cond.shape[0], self.cfg.pred_horizon, self.ctx.act_dim), self.sample_gen)
        steps = self.cfg.diffusion_steps if self.cfg.inference == "ddpm" else self.cfg.inference_steps
        self.infer_sched.set_timesteps(steps)
        for t in self.infer_sched.timesteps:
            eps = self.ema_model(x, t.to(self.device).expand(cond.shape[0]), cond)
            x = self.infer_sched.step(eps, t, x, generator=self.sample_gen).prev_sample
        return x

    def acting_state_dict(self) -> dict:  # the EMA weights are what acts
        return dict(super().acting_state_dict(), ema=self.ema.state_dict())

    def load_acting_state_dict(self, state: dict) -> None:
        super().load_acting_state_dict(state)
        self.ema.load_state_dict(state["ema"])
        self.ema.to(self.device)

    def state_dict(self) -> dict:
        return dict(super().state_dict(), ema=self.ema.state_dict(), lr_sched=self.lr_sched.state_dict())

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.ema.load_state_dict(state["ema"])
        self.ema.to(self.device)
        self.lr_sched.load_state_dict(state["lr_sched"])
