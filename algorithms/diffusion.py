"""Diffusion Policy (paper §III-F, with the settings of the authors' reference implementation).

A 1-D temporal U-Net denoises an action chunk (P x 18), conditioned through FiLM on
[diffusion-step embedding, observation window]. Training: DDPM with 100 steps
(`squaredcos_cap_v2` betas), epsilon prediction, MSE on the noise; AdamW with a cosine
schedule and linear warm-up; an EMA of the weights is kept *apart* from the training weights
and is what evaluation uses (the reference copied it over the training net instead).
Inference: DDPM with all 100 steps (default) or DDIM with `inference_steps` steps, either
deterministic (`ddim_eta` 0) or drawing the DDPM posterior's noise on its strided steps (1): a
net trained briefly is several times less accurate deterministic than stochastic.
"""
from __future__ import annotations

import copy
import math

import torch
from torch import nn
from torch.nn import functional as F

from algorithms.common.base import register
from algorithms.common.chunked_policy import ChunkedImitator
from algorithms.config.diffusion import DiffusionConfig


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

    def forward_cl(self, x: torch.Tensor, film: torch.Tensor) -> torch.Tensor:
        """Channels-last x (B, L, Cin) with this block's precomputed FiLM output (B, 2 Cout)."""
        scale, bias = film.unsqueeze(1).chunk(2, dim=-1)
        h = _conv_block_cl(x, self.c1)
        skip = x if isinstance(self.skip, nn.Identity) else _conv_cl(x, self.skip)
        return _conv_block_cl(scale * h + bias, self.c2) + skip


# ------------------------------------------------------------------ inference fast path
# At acting time the U-Net runs on tiny activations (batch x 8 steps) with 67 M weights: each
# forward is bound by reading the weights (batch 1) or by FLOPs (batch 10), and PyTorch's
# generic CPU convolution (`_slow_conv2d` / oneDNN at these shapes) reaches half of either.
# The path below keeps activations channels-last (B, L, C) and runs every convolution as one
# matrix product over im2col columns (weights used in place: (Cout, Cin * K) is a view), the
# GroupNorm over the channel groups, and the FiLM projections of all denoising steps of a
# call in one batched product each (they only depend on the step and the observation).
# Same arithmetic as `forward` up to float rounding (tests/test_inference.py: <= 1e-5).
def _conv_cl(x: torch.Tensor, conv: nn.Conv1d) -> torch.Tensor:
    """`conv` (stride s, padding p) on channels-last x (B, L, Cin) -> (B, L', Cout)."""
    w = conv.weight
    cout, cin, k = w.shape
    (s,), (p,) = conv.stride, conv.padding
    if k == 1 and s == 1 and p == 0:
        return F.linear(x, w.reshape(cout, cin), conv.bias)
    cols = F.pad(x, (0, 0, p, p)).unfold(1, k, s)  # (B, L', Cin, K): Conv1d's weight order
    b, lout = cols.shape[:2]
    return F.linear(cols.reshape(b, lout, cin * k), w.reshape(cout, cin * k), conv.bias)


def _conv_transpose_cl(x: torch.Tensor, conv: nn.ConvTranspose1d) -> torch.Tensor:
    """`conv` on channels-last x (B, L, Cin) -> (B, L', Cout): one product, then the taps'
    overlap-add (kernel 4, stride 2, padding 1, as the U-Net uses; else the library op)."""
    w = conv.weight  # (Cin, Cout, K)
    cin, cout, k = w.shape
    if (k, conv.stride[0], conv.padding[0], conv.output_padding[0]) != (4, 2, 1, 0):
        return conv(x.transpose(1, 2)).transpose(1, 2)
    b, n, _ = x.shape
    z = torch.matmul(x, w.reshape(cin, cout * k)).view(b, n, cout, k)
    # output 2m gets taps 1 (input m) and 3 (input m-1); output 2m+1 taps 2 (m) and 0 (m+1)
    even = z[..., 1].clone()
    even[:, 1:] += z[:, :-1, :, 3]
    odd = z[..., 2].clone()
    odd[:, :-1] += z[:, 1:, :, 0]
    out = torch.stack([even, odd], 2).view(b, 2 * n, cout)
    return out + conv.bias if conv.bias is not None else out


def _group_norm_cl(x: torch.Tensor, gn: nn.GroupNorm) -> torch.Tensor:
    b, n, c = x.shape
    xg = x.view(b, n, gn.num_groups, c // gn.num_groups)
    var, mean = torch.var_mean(xg, dim=(1, 3), keepdim=True, unbiased=False)
    y = ((xg - mean) * torch.rsqrt(var + gn.eps)).view(b, n, c)
    return y * gn.weight + gn.bias if gn.affine else y


def _conv_block_cl(x: torch.Tensor, block: nn.Sequential) -> torch.Tensor:
    conv, gn, _ = block
    return F.mish(_group_norm_cl(_conv_cl(x, conv), gn))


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

    # ---------------------------------------------------------------- inference fast path
    def film_blocks(self) -> list[FiLMResBlock]:
        """The FiLM blocks in the order `forward` uses them."""
        return ([b for r1, r2, _ in self.down for b in (r1, r2)] + list(self.mid)
                + [b for r1, r2, _ in self.up for b in (r1, r2)])

    def films(self, t: torch.Tensor, obs_flat: torch.Tensor) -> list[torch.Tensor]:
        """Every FiLM block's (S, B, 2 Cout) scale/bias for S timesteps `t` and B observations
        (one product per block for all steps of a call instead of one per step)."""
        emb = self.step(t)  # (S, step_dim)
        s, b = emb.shape[0], obs_flat.shape[0]
        cond = torch.cat([emb.unsqueeze(1).expand(s, b, -1),
                          obs_flat.unsqueeze(0).expand(s, b, -1)], dim=-1)
        cond = self.film_blocks()[0].film[0](cond)  # the Mish every FiLM starts with
        return [blk.film[1](cond) for blk in self.film_blocks()]

    def forward_cl(self, x: torch.Tensor, films: list[torch.Tensor]) -> torch.Tensor:
        """`forward` given the FiLM outputs of one step (`films(t, obs)[i][step]` per block):
        x (B, P, act) -> predicted noise (B, P, act). Inference only (no autograd needed)."""
        it = iter(films)
        h, skips = x, []
        for r1, r2, down in self.down:
            h = r2.forward_cl(r1.forward_cl(h, next(it)), next(it))
            skips.append(h)
            h = h if isinstance(down, nn.Identity) else _conv_cl(h, down)
        for m in self.mid:
            h = m.forward_cl(h, next(it))
        for r1, r2, up in self.up:
            h = r2.forward_cl(r1.forward_cl(torch.cat([h, skips.pop()], dim=-1), next(it)), next(it))
            h = _conv_transpose_cl(h, up)
        return _conv_cl(_conv_block_cl(h, self.final[0]), self.final[1])


@register
class Diffusion(ChunkedImitator):
    name = "diffusion"
    Config = DiffusionConfig
    film_rows = 512  # FiLM rows computed per batched product at acting time (bounds their memory)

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
        self.schedulers = {"ddpm": DDPMScheduler(**sched), "ddim": DDIMScheduler(**sched)}
        self.infer_sched = self.schedulers[cfg.inference]
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        total = max(1, self.batches_per_epoch() * int(cfg.epochs))
        self.lr_sched = get_cosine_schedule_with_warmup(self.opt, cfg.warmup_steps, total)
        # foreach: one fused update over all parameters instead of a Python loop over them
        self.ema = EMAModel(self.model.parameters(), decay=cfg.ema_decay, foreach=True)
        self.ema_model = copy.deepcopy(self.model).requires_grad_(False)

    def loss(self, obs_w, chunk):
        b = chunk.shape[0]
        noise = self.randn(chunk.shape, self.gen)
        t = torch.randint(0, self.cfg.diffusion_steps, (b,), generator=self.gen).to(self.device)
        noisy = self.noise_sched.add_noise(chunk, noise, t)
        return {"loss": nn.functional.mse_loss(self.model(noisy, t, obs_w.flatten(1)), noise)}

    def heldout_terms(self, obs_w, chunk, generator):
        """The EMA net's denoising MSE at a few fixed timesteps (`denoise_t<t>`; loss = their
        mean); baseline: predicting no noise, MSE = E[eps^2]. Diagnostic: the action error of
        DDPM (all steps) against DDIM (`inference_steps`) on the first rows."""
        self.sync_ema()
        T, cond = self.cfg.diffusion_steps, obs_w.flatten(1)
        out, losses, base = {}, [], []
        for t in sorted({0, T // 10, T // 2, T - 1}):
            noise = self.randn(chunk.shape, generator)
            tt = torch.full((len(chunk),), t, device=self.device)
            noisy = self.noise_sched.add_noise(chunk, noise, tt)
            losses.append(float(nn.functional.mse_loss(self.ema_model(noisy, tt, cond), noise)))
            base.append(float(noise.pow(2).mean()))
            out[f"denoise_t{t}"] = losses[-1]
        out.update(loss=sum(losses) / len(losses), baseline_loss=sum(base) / len(base))
        out.update(self.sampler_comparison(obs_w[:self.COMPARE_ROWS], chunk[:self.COMPARE_ROWS],
                                           generator))
        return out

    COMPARE_ROWS = 32  # held-out windows on which DDPM and DDIM are compared

    def sampler_comparison(self, obs_w, chunk, generator) -> dict:
        from algorithms.common.validation import action_errors

        cfg, out = self.cfg, {}
        executed = slice(cfg.obs_horizon - 1, cfg.obs_horizon - 1 + cfg.action_horizon)
        target = self.act_norm.inverse(chunk)[:, executed]
        for kind, steps in (("ddpm", cfg.diffusion_steps), ("ddim", cfg.inference_steps)):
            schedule = self._schedule(kind, steps)
            noisy = sum(step[5] is not None for step in schedule)
            noise = self.randn((len(chunk), 1 + noisy, *chunk.shape[1:]), generator)
            with torch.inference_mode():
                pred = self.act_norm.inverse(self.predict(obs_w, noise, kind, steps).float())
            for key, v in action_errors(pred[:, executed], target).items():
                out[f"{kind}_{key}"] = v
        return out

    def after_update(self) -> None:
        self.lr_sched.step()
        self.ema.step(self.model.parameters())

    def sync_ema(self) -> None:
        """Copy the EMA weights into the separate evaluation network (training weights untouched)."""
        self.ema.copy_to(self.ema_model.parameters())

    def reset_episodes(self, n: int, streams) -> None:
        super().reset_episodes(n, streams)
        self.sync_ema()  # once per set of episodes: every chunk of it uses the current EMA

    def acting_noise(self, n: int) -> torch.Tensor:
        """(n, 1 + noisy steps, P, act): each rollout's start sample, then one draw per noisy
        step, in the order diffusers' scheduler draws them, from its own stream, in one pass
        before the loop (and one copy to the device)."""
        noisy = sum(step[5] is not None for step in self._schedule())
        self.streams.check(n)
        return self.streams.normal_sequence(1 + noisy, self.cfg.pred_horizon, self.ctx.act_dim)

    def predict(self, obs_w, noise=None, kind: str | None = None, steps: int | None = None):
        """The denoising loop on the fast path: precomputed scheduler constants, FiLM
        projections of up to `film_rows` (step, rollout) rows at once, channels-last U-Net.
        `kind`, `steps`: another sampler than the run's (ddpm | ddim, with `noise` given)."""
        cond = obs_w.flatten(1)
        b = cond.shape[0]
        schedule = self._schedule(kind, steps)
        timesteps = self._timesteps[self._schedule_key(kind, steps)]
        z = self.acting_noise(b) if noise is None else noise
        x, drawn = z[:, 0], 1
        chunk = max(1, self.film_rows // b)
        for i0 in range(0, len(schedule), chunk):
            part = schedule[i0:i0 + chunk]
            films = self.ema_model.films(timesteps[i0:i0 + chunk], cond)
            for j, step in enumerate(part):
                eps = self.ema_model.forward_cl(x, [f[j] for f in films])
                noise = None
                if step[5] is not None:
                    noise, drawn = z[:, drawn], drawn + 1
                x = self._step(step, eps, x, noise)
        return x

    def predict_reference(self, obs_w):
        """The straightforward loop (diffusers' scheduler step, `forward` per step): what the
        fast path must reproduce (tests/test_inference.py). diffusers draws each rollout's
        step noise from that rollout's generator when given one generator per row."""
        cond = obs_w.flatten(1)
        self.streams.check(cond.shape[0])
        x = self.streams.normal(self.cfg.pred_horizon, self.ctx.act_dim)
        steps = self.cfg.diffusion_steps if self.cfg.inference == "ddpm" else self.cfg.inference_steps
        self.infer_sched.set_timesteps(steps)
        eta = {"eta": float(self.cfg.ddim_eta)} if self.cfg.inference == "ddim" else {}
        for t in self.infer_sched.timesteps:
            eps = self.ema_model(x, t.to(self.device).expand(cond.shape[0]), cond)
            x = self.infer_sched.step(eps, t, x, generator=self.streams.gens, **eta).prev_sample
        return x

    def _steps(self) -> int:
        return self.cfg.diffusion_steps if self.cfg.inference == "ddpm" else self.cfg.inference_steps

    def _schedule_key(self, kind: str | None, steps: int | None) -> tuple:
        kind = kind or self.cfg.inference
        return kind, steps or self._steps(), float(self.cfg.ddim_eta) if kind == "ddim" else 0.0

    def _schedule(self, kind: str | None = None, steps: int | None = None) -> list[tuple]:
        """Per inference step: (t, sqrt(1 - abar_t), sqrt(abar_t), x0 coefficient, sample
        coefficient, noise std or None), as diffusers' DDPM / DDIM (`ddim_eta`) step computes
        them (same float32 scalar arithmetic), once per setting instead of every step; also
        the setting's timestep tensor on the device (`_timesteps`). Default: the run's."""
        key = self._schedule_key(kind, steps)
        kind, steps = key[0], key[1]
        cache = self.__dict__.setdefault("_schedule_cache", {})
        if key in cache:
            return cache[key]
        sch = self.schedulers[kind]
        sch.set_timesteps(steps)
        out = []
        for t in sch.timesteps.tolist():
            ab_t = sch.alphas_cumprod[t]
            if kind == "ddpm":
                prev = sch.previous_timestep(t)
                prev = int(prev) if not torch.is_tensor(prev) else int(prev.item())
                ab_prev = sch.alphas_cumprod[prev] if prev >= 0 else sch.one
                beta_t, beta_prev = 1 - ab_t, 1 - ab_prev
                alpha_cur = ab_t / ab_prev
                c_x0 = (ab_prev ** 0.5 * (1 - alpha_cur)) / beta_t
                c_x = alpha_cur ** 0.5 * beta_prev / beta_t
                std = (sch._get_variance(t) ** 0.5) if t > 0 else None
                if sch.config.variance_type != "fixed_small":
                    raise NotImplementedError(sch.config.variance_type)
                out.append((t, beta_t ** 0.5, ab_t ** 0.5, c_x0, c_x, std, "ddpm"))
            else:
                prev = t - sch.config.num_train_timesteps // sch.num_inference_steps
                ab_prev = sch.alphas_cumprod[prev] if prev >= 0 else sch.final_alpha_cumprod
                beta_t = 1 - ab_t
                eta = float(self.cfg.ddim_eta)
                # diffusers draws a step's noise whenever eta > 0 (std 0 on the last step)
                std = eta * sch._get_variance(t, prev) ** 0.5 if eta > 0 else None
                c_eps = (1 - ab_prev - (std ** 2 if std is not None else 0)) ** 0.5
                out.append((t, beta_t ** 0.5, ab_t ** 0.5, ab_prev ** 0.5, c_eps, std, "ddim"))
        cache[key] = out
        self.__dict__.setdefault("_timesteps", {})[key] = torch.tensor(
            [step[0] for step in out], device=self.device)
        return out

    def _step(self, step: tuple, eps: torch.Tensor, x: torch.Tensor,
              noise: torch.Tensor | None) -> torch.Tensor:
        """One scheduler step (epsilon prediction, x0 clipped to [-1, 1]) with `_schedule`'s
        constants; `noise` is the step's standard-normal draw (DDPM steps with t > 0, every
        DDIM step when `ddim_eta` > 0)."""
        t, s_beta, s_alpha, c_x0, c_x, std, kind = step
        x0 = ((x - s_beta * eps) / s_alpha).clamp(-1.0, 1.0)
        if kind == "ddim":  # prev = sqrt(abar_prev) x0 + sqrt(1 - abar_prev - std^2) eps + std z
            prev = c_x0 * x0 + c_x * eps
        else:
            prev = c_x0 * x0 + c_x * x
        if std is not None:
            prev = prev + std * noise.to(eps.dtype)
        return prev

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
