"""Implicit behavioural cloning (paper §III-C; settings of the authors' reference code).

Energy model: E(o, a) is a scalar MLP over [o_{t-H+1}, ..., o_t, a] (H = `obs_history` = 2:
[o_{t-1}, o_t], the first observation repeated at an episode's start). Its trunk is a dense
projection to `width` followed by ResNet pre-activation blocks (x <- x + W2 act(W1 act(x)),
dropout before each dense layer; `depth` dense layers in blocks of two, an odd last one
alone), then a dense layer to the energy. Observations are z-scored, actions min-max
normalised to [-1, 1], both with the training data's statistics (all of it; the reference
used 5000 samples). The policy is argmin_a E(o, a); low energy = likely action.

Langevin MCMC (the reference's sampler), in normalised action space, inside the box
[lo, hi] = the data's range widened by `uniform_margin` (5 %) of its width on each side,
i.e. [-1.1, 1.1]:
    a_0 ~ U(lo, hi)
    step_k = (s_0 - s_N) (1 - k / (N - 1))^p + s_N          k = 0 .. N-1 (0.1 -> 1e-5, p = 2)
    delta  = step_k (0.5 dE/da(o, a_k) + sigma n_k),   n_k ~ N(0, I)          (sigma = 1)
    a_{k+1} = clip(a_k - clip(delta, -c, c), lo, hi)                          (c = 0.1)
The gradient dE/da is taken afresh at every step and the chain is detached (no gradient flows
through it to the network); during training the chain runs the network in eval mode (no
dropout), as the reference's `training=False` chain. c is in the units where the data spans
[-1, 1] (the reference's sampler scales it by the box's half-width, 1.1).

Loss on a minibatch of B transitions, with K = `counter_examples` Langevin samples each
(one chain of B*K samples, the observation repeated, one tensor):
    InfoNCE   = -log softmax(-E(o, [a*, a~_1..a~_K]) / T)[0]      (the expert action a* first)
    penalty   = mean over the 1 + K actions of max(0, |dE/da|_inf - margin)^2
    loss      = InfoNCE + w * penalty
As in the reference, the gradient penalty is taken on the final set of actions (the expert
action with its counter-examples) and is differentiated with respect to the network weights
(double backward). Adam, lr 1e-4 decayed continuously by 0.99 every 100 steps (TF's
ExponentialDecay, here `ExponentialLR` with gamma = 0.99^(1/100) stepped per step).

Inference: `inference_samples` (512) uniform samples per observation, the same chain length
as training's counter-examples (`langevin_steps`, 100; `inference_langevin_steps` may set
another for experiments) with the same schedule and noise, then the lowest-energy sample
(greedy). Trained against shorter chains than it acts with, the model meets when acting
actions whose energy training never raised.
All rollouts' samples form one chain tensor (n * 512, act). Every random number is drawn on
the CPU and moved to the device, so a run samples the same on any device: training's from the
`MINIBATCH` generator step by step; acting's from each rollout's own stream (`reset`), a
rollout's whole chain in one draw, copied once (pinned on CUDA) before the chain runs. Training is fp32
(`precision=bf16` is not applied: the energy gradients drive the sampler).
"""
from __future__ import annotations

from typing import Callable

import torch
from torch import nn

from algorithms.common.base import Algorithm, check_one_mode, register
from algorithms.common.chunking import ObservationHistory, window_indices
from algorithms.common.data import (buffer_state, load_buffer_state, sample_minibatches,
                                    transition_buffer)
from algorithms.common.networks import activation
from algorithms.common.normalizers import MinMax, Normalizer
from algorithms.common.policy import ActingPolicy, in_blocks
from algorithms.config.ibc import IBCConfig
from bimanual.seeding import Purpose, RolloutStreams


# --------------------------------------------------------------------------- energy model
class ResNetPreActivation(nn.Module):
    """Dense projection to `width`, then pre-activation residual blocks of two dense layers
    (act -> dropout -> dense, twice; an odd `depth` ends with a one-layer block)."""

    def __init__(self, in_dim: int, width: int, depth: int, act: str, dropout: float):
        super().__init__()
        self.project = nn.Linear(in_dim, width)
        sizes = [2] * (depth // 2) + [1] * (depth % 2)
        self.blocks = nn.ModuleList(
            nn.Sequential(*[m for _ in range(n) for m in
                            (activation(act)(), nn.Dropout(dropout), nn.Linear(width, width))])
            for n in sizes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.project(x)
        for block in self.blocks:
            x = x + block(x)
        return x


class EnergyMLP(nn.Module):
    """E(obs_flat, action) -> (N,): the trunk over [obs_flat, action], then one scalar."""

    def __init__(self, obs_in: int, act_dim: int, width: int, depth: int, act: str, dropout: float):
        super().__init__()
        self.trunk = ResNetPreActivation(obs_in + act_dim, width, depth, act, dropout)
        self.energy = nn.Linear(width, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.energy(self.trunk(torch.cat([obs, action], dim=-1))).squeeze(-1)


class EnergyGrad:
    """dE/da of an `EnergyMLP` at fixed observations, by hand (inference fast path).

    The observations' part of the first layer is computed once per call (it is the same at
    every Langevin step: W [o, a] + b = (W_o o + b) + W_a a), and the backward pass is
    written out for the ReLU trunk: only what dE/da needs (no weight gradients, no autograd
    graph), the head's constant gradient pushed through the last layer once for all rows.
    Same arithmetic as autograd up to float rounding (tests/test_inference.py)."""

    def __init__(self, model: EnergyMLP, obs: torch.Tensor, repeats: int):
        lin = model.trunk.project
        d = obs.shape[-1]
        self.w_act = lin.weight[:, d:].contiguous()                  # (W, act)
        self.w_act_t = self.w_act.t()                                # (act, W)
        self.obs_proj = nn.functional.linear(obs, lin.weight[:, :d], lin.bias)
        self.obs_proj = self.obs_proj.repeat_interleave(repeats, 0)  # (n * repeats, W)
        self.blocks = [[m for m in b if isinstance(m, nn.Linear)] for b in model.trunk.blocks]
        self.head = model.energy
        self.g_head = model.energy.weight                            # (1, W): dE/dx of the head
        if len(self.blocks[-1]) == 2:  # dE/du2 of the last block is the same for every row
            self.g_last = self.g_head @ self.blocks[-1][1].weight    # (1, W)

    @staticmethod
    def supports(model: EnergyMLP) -> bool:
        return (type(model) is EnergyMLP and not model.training
                and all(isinstance(m, (nn.ReLU, nn.Dropout, nn.Linear))
                        for b in model.trunk.blocks for m in b))

    def _forward(self, a: torch.Tensor, rows: slice):
        x = torch.addmm(self.obs_proj[rows], a, self.w_act_t)
        saved = []
        for layers in self.blocks:
            h, us = x, []
            for lin in layers:
                u = torch.relu(h) if h is x else h.relu_()  # in place on a layer's own output
                us.append(u)
                h = nn.functional.linear(u, lin.weight, lin.bias)
            saved.append(us)
            x = h.add_(x)  # x + h (the block's output is not needed again)
        return x, saved

    def energy(self, a: torch.Tensor, rows: slice = slice(None)) -> torch.Tensor:
        return self.head(self._forward(a, rows)[0]).squeeze(-1)

    def grad(self, a: torch.Tensor, rows: slice = slice(None)) -> torch.Tensor:
        """dE/da (N, act) of the rows' energies (each row's own gradient)."""
        _, saved = self._forward(a, rows)
        tb = torch.ops.aten.threshold_backward
        g = None  # dE/dx after the current block (the head's weight, the same for all rows)
        for layers, us in zip(reversed(self.blocks), reversed(saved)):
            gh = self.g_head.expand(a.shape[0], -1) if g is None else g
            for j in reversed(range(len(layers))):
                if g is None and j == len(layers) - 1 and len(layers) == 2:
                    gu = self.g_last.expand(a.shape[0], -1)
                else:
                    gu = gh @ layers[j].weight
                gh = tb(gu, us[j], 0)
            g = gh + (self.g_head if g is None else g)
        return g @ self.w_act


# ----------------------------------------------------------------------------- sampling
def step_sizes(cfg: IBCConfig, n: int) -> list[float]:
    """The polynomially decayed schedule step_0 = init .. step_{n-1} = final."""
    s0, s1, p = cfg.langevin_step_init, cfg.langevin_step_final, cfg.langevin_power
    if n == 1:
        return [s0]
    return [(s0 - s1) * (1 - k / (n - 1)) ** p + s1 for k in range(n)]


Noise = Callable[[int], torch.Tensor]  # chain step k -> its (N, act) standard-normal draw


def generator_noise(generator: torch.Generator, shape, device) -> Noise:
    """Each chain step's noise drawn when it is needed from one CPU generator (training)."""
    return lambda _k: torch.randn(shape, generator=generator).to(device)


def langevin(energy: Callable[[torch.Tensor], torch.Tensor], actions: torch.Tensor,
             cfg: IBCConfig, steps: int, lo: float, hi: float,
             noise: Noise | torch.Generator) -> torch.Tensor:
    """Run the Langevin chain of the module docstring on `actions` (N, act); `energy` maps
    (N, act) -> (N,). Returns the detached final samples. `noise` gives step k's draw (a
    generator: drawn on it, on the CPU, and moved to the actions' device)."""
    if isinstance(noise, torch.Generator):
        noise = generator_noise(noise, actions.shape, actions.device)
    a = actions.detach()
    with torch.enable_grad():
        for i, step in enumerate(step_sizes(cfg, steps)):
            a.requires_grad_(True)
            (grad,) = torch.autograd.grad(energy(a).sum(), a)
            n_k = noise(i)
            delta = step * (0.5 * grad + cfg.langevin_noise * n_k)
            c = cfg.langevin_delta_clip
            a = (a.detach() - delta.clamp(-c, c)).clamp(lo, hi)
    return a


def langevin_fast(eg: EnergyGrad, actions: torch.Tensor, cfg: IBCConfig, steps: int, lo: float,
                  hi: float, noise: Noise, rows: int | None = 512) -> torch.Tensor:
    """`langevin` with `EnergyGrad`: the same chain and the same noise draws, the rows handled
    `rows` at a time so that each block's activations stay in a CPU's cache (None: all rows
    in one pass, as on a GPU)."""
    a = actions.detach().clone()
    n, c = a.shape[0], cfg.langevin_delta_clip
    rows = rows or n
    for i, step in enumerate(step_sizes(cfg, steps)):
        n_k = noise(i)
        for r0 in range(0, n, rows):
            r = slice(r0, min(n, r0 + rows))
            delta = step * (0.5 * eg.grad(a[r], r) + cfg.langevin_noise * n_k[r])
            a[r] = (a[r] - delta.clamp(-c, c)).clamp(lo, hi)
    return a


class frozen:
    """Parameters with requires_grad off inside (the chains need dE/da, never dE/dW)."""

    def __init__(self, module: nn.Module):
        self.params = list(module.parameters())

    def __enter__(self):
        self.flags = [p.requires_grad for p in self.params]
        for p in self.params:
            p.requires_grad_(False)

    def __exit__(self, *exc):
        for p, f in zip(self.params, self.flags):
            p.requires_grad_(f)


def uniform(shape, lo: float, hi: float, generator: torch.Generator, device) -> torch.Tensor:
    return (lo + (hi - lo) * torch.rand(shape, generator=generator)).to(device)


# ---------------------------------------------------------------------------- algorithm
@register
class IBC(Algorithm):
    name = "ibc"
    Config = IBCConfig
    unit = "steps"

    def __init__(self, cfg: IBCConfig, ctx):
        super().__init__(cfg, ctx)
        data = ctx.dataset.data
        obs, actions = data["observation"].float(), data["action"].float()
        # training pairs: for transition t, o[t-H+1 .. t] within its episode (first repeated)
        obs_idx, _ = window_indices(data["episode"], cfg.obs_history, 1)
        self.obs_norm = Normalizer(ctx.obs_dim, "expertdata").fit(obs).to(self.device)
        self.act_norm = MinMax(ctx.act_dim).fit(actions).to(self.device)
        self.lo, self.hi = -1.0 - 2 * cfg.uniform_margin, 1.0 + 2 * cfg.uniform_margin
        self.model = EnergyMLP(ctx.obs_dim * cfg.obs_history, ctx.act_dim, cfg.width, cfg.depth,
                               cfg.activation, cfg.dropout).to(self.device)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=cfg.lr)
        self.lr_sched = torch.optim.lr_scheduler.ExponentialLR(
            self.opt, gamma=cfg.lr_decay ** (1.0 / cfg.lr_decay_steps))
        self.gen = ctx.torch_generator(Purpose.MINIBATCH)        # minibatches, training chains
        self.streams = RolloutStreams([], self.device)  # the acting rollouts' own (`reset_episodes`)
        self.buffer = transition_buffer({"obs_window": obs[obs_idx], "action": actions},
                                        ["obs_window", "action"], self.gen, replacement=True)
        self.history = ObservationHistory(cfg.obs_history)
        self.total_steps = int(cfg.iterations)

    # ------------------------------------------------------------------------- training
    def features(self, obs_window: torch.Tensor) -> torch.Tensor:
        """(n, H, obs) raw -> (n, H * obs) z-scored."""
        return self.obs_norm(obs_window).flatten(1)

    def chain(self, obs: torch.Tensor, k: int, steps: int, init: torch.Tensor,
              noise: Noise) -> torch.Tensor:
        """k Langevin samples per observation row of `obs` (n, D) from `init` (n * k, act):
        (n, k, act), detached."""
        n = obs.shape[0]
        obs_rep = obs.repeat_interleave(k, 0)
        with frozen(self.model):
            out = langevin(lambda a: self.model(obs_rep, a), init, self.cfg, steps, self.lo,
                           self.hi, noise)
        return out.view(n, k, -1)

    def training_chain(self, obs: torch.Tensor, k: int, steps: int) -> torch.Tensor:
        """The counter-examples' chain, its draws from the training generator."""
        shape = (obs.shape[0] * k, self.ctx.act_dim)
        init = uniform(shape, self.lo, self.hi, self.gen, self.device)
        return self.chain(obs, k, steps, init, generator_noise(self.gen, shape, self.device))

    def acting_draws(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The inference chain's start samples (n, K, act) and noise (n, steps, K, act), each
        rollout's from its own stream in one draw, moved to the device in one copy each."""
        cfg, act = self.cfg, self.ctx.act_dim
        k, steps = cfg.inference_samples, cfg.acting_chain_steps
        self.streams.check(n)
        return self.streams.uniform(self.lo, self.hi, k, act), self.streams.normal(steps, k, act)

    @staticmethod
    def _flat_draws(init: torch.Tensor, chain: torch.Tensor) -> tuple[torch.Tensor, Noise]:
        """`acting_draws` as one chain tensor (n * K, act) and its step-noise function."""
        n, k, act = init.shape
        return init.reshape(n * k, act), lambda i: chain[:, i].reshape(n * k, act)

    def loss(self, obs: torch.Tensor, expert: torch.Tensor) -> dict[str, torch.Tensor]:
        """InfoNCE + gradient penalty on normalised (B, D) observations, (B, act) actions."""
        cfg = self.cfg
        b, k = obs.shape[0], cfg.counter_examples
        self.model.eval()
        negatives = self.training_chain(obs, k, cfg.langevin_steps)
        self.model.train()
        actions = torch.cat([expert.unsqueeze(1), negatives], 1).reshape(b * (1 + k), -1)
        penalise = cfg.grad_penalty_weight > 0
        actions.requires_grad_(penalise)
        energy = self.model(obs.repeat_interleave(1 + k, 0), actions)
        logits = -energy.view(b, 1 + k) / cfg.temperature
        expert_first = torch.zeros(b, dtype=torch.long, device=obs.device)
        nce = nn.functional.cross_entropy(logits, expert_first)
        out = {"nce": nce, "loss": nce}
        if penalise:
            (grad,) = torch.autograd.grad(energy.sum(), actions, create_graph=True)
            norms = grad.abs().amax(-1)
            out["grad_norm"] = norms.detach().mean()
            out["penalty"] = (norms - cfg.grad_penalty_margin).clamp_min(0).pow(2).mean()
            out["loss"] = nce + cfg.grad_penalty_weight * out["penalty"]
        return out

    def train_until(self, step: int) -> None:
        cfg = self.cfg
        while self.step < step:
            (batch,) = sample_minibatches(self.buffer, 1, cfg.batch_size, self.device)
            terms = self.loss(self.features(batch["obs_window"]), self.act_norm(batch["action"]))
            self.opt.zero_grad(set_to_none=True)
            terms["loss"].backward()
            self.opt.step()
            self.lr_sched.step()
            self.step += 1
            self.ctx.progress(self.step)
            if self.step % cfg.log_every == 0:
                metrics = {f"train/{k}": float(v.detach()) for k, v in terms.items()}
                metrics["train/lr"] = self.opt.param_groups[0]["lr"]
                self.ctx.log(metrics, self.step)

    # --------------------------------------------------------------------------- acting
    chain_rows = 512  # rows of the inference chain per pass on a CPU (cache-sized); GPU: one pass

    def predict(self, obs_window: torch.Tensor, init: torch.Tensor | None = None,
                chain: torch.Tensor | None = None) -> torch.Tensor:
        """(n, H, obs) raw -> (n, act) raw: the lowest-energy sample of each row's chain
        (`EnergyGrad` for the ReLU trunk; otherwise `predict_reference`). `init`, `chain`:
        the rows' `acting_draws` (None: drawn here)."""
        cfg = self.cfg
        self.model.eval()
        if init is None:
            init, chain = self.acting_draws(obs_window.shape[0])
        if not EnergyGrad.supports(self.model):
            return self.predict_reference(obs_window, init, chain)
        with torch.inference_mode():
            obs = self.features(obs_window)
            n, k = obs.shape[0], cfg.inference_samples
            eg = EnergyGrad(self.model, obs, k)
            init, noise = self._flat_draws(init, chain)
            rows = None if self.device.type == "cuda" else self.chain_rows
            samples = langevin_fast(eg, init, cfg, cfg.acting_chain_steps, self.lo, self.hi,
                                    noise, rows)
            energy = eg.energy(samples).view(n, k)
            best = samples.view(n, k, -1)[torch.arange(n, device=samples.device), energy.argmin(1)]
            out = self.act_norm.inverse(best)
        return out.clone()  # an ordinary tensor: callers may write into what they get

    @torch.no_grad()
    def predict_reference(self, obs_window: torch.Tensor, init: torch.Tensor | None = None,
                          chain: torch.Tensor | None = None) -> torch.Tensor:
        """The straightforward path (autograd for dE/da, the whole network every step)."""
        cfg = self.cfg
        self.model.eval()
        obs = self.features(obs_window)
        if init is None:
            init, chain = self.acting_draws(obs.shape[0])
        samples = self.chain(obs, cfg.inference_samples, cfg.acting_chain_steps,
                             *self._flat_draws(init, chain))
        n, k, _ = samples.shape
        energy = self.model(obs.repeat_interleave(k, 0), samples.reshape(n * k, -1)).view(n, k)
        best = samples[torch.arange(n, device=samples.device), energy.argmin(1)]
        return self.act_norm.inverse(best)

    RANK_SAMPLES = 64  # uniform actions the expert's energy is ranked among (held out)

    def heldout(self, data, rows, streams, generator) -> dict:
        """InfoNCE on held-out pairs, its counter-examples from the acting chain's length
        (drawn on `generator`: what acting meets, not what training pushed up, when the two
        lengths differ; then `loss_training_chain` is the one against training's length too),
        the Langevin argmin at the inference settings, and diagnostics: the
        expert action's energy rank among `RANK_SAMPLES` uniform actions (`rank_median`,
        `top1`: ranked first), the inference chain's mean energy drop (`langevin_drop`) and
        how the chosen action's energy compares with the expert action's: `energy_gap`, the
        mean of E(a*) - E(chosen), and `argmin_below_expert`, the share of rows where the
        chosen action has the lower energy. Far from the expert with a negative gap, the
        sampler missed the expert's basin; with a positive gap, the model prefers another action."""
        cfg = self.cfg
        obs_idx, _ = window_indices(data["episode"], cfg.obs_history, 1)
        window = data["observation"].float()[obs_idx[rows]].to(self.device)
        expert = data["action"][rows].float().to(self.device)
        self.model.eval()
        obs, a_star = self.features(window), self.act_norm(expert)
        n, k = len(obs), cfg.counter_examples
        shape = (n * k, self.ctx.act_dim)
        init = uniform(shape, self.lo, self.hi, generator, self.device)
        noise = generator_noise(generator, shape, self.device)

        def info_nce(steps: int) -> float:
            negatives = self.chain(obs, k, steps, init, noise)
            pairs = torch.cat([a_star.unsqueeze(1), negatives], 1).reshape(n * (1 + k), -1)
            energy = self.model(obs.repeat_interleave(1 + k, 0), pairs)
            return float(nn.functional.cross_entropy(
                -energy.view(n, 1 + k) / cfg.temperature,
                torch.zeros(n, dtype=torch.long, device=self.device)))

        nce = info_nce(cfg.acting_chain_steps)
        extra = ({} if cfg.acting_chain_steps == cfg.langevin_steps
                 else {"loss_training_chain": info_nce(cfg.langevin_steps)})
        m = self.RANK_SAMPLES
        uni = uniform((n * m, self.ctx.act_dim), self.lo, self.hi, generator, self.device)
        e_uni = self.model(obs.repeat_interleave(m, 0), uni).view(n, m)
        e_star = self.model(obs, a_star)
        rank = (e_uni < e_star.unsqueeze(1)).sum(1).float()
        saved, self.streams = self.streams, streams
        try:
            init, chain = self.acting_draws(n)
            flat_init, _ = self._flat_draws(init, chain)
            e0 = self.model(obs.repeat_interleave(cfg.inference_samples, 0), flat_init)
            pred = self.predict(window, init, chain)
        finally:
            self.streams = saved
        e_end = self.model(obs, self.act_norm(pred))
        gap = (e_star - e_end).flatten()
        return {"loss": nce, **extra, "baseline_loss": float(torch.log(torch.tensor(1.0 + k))),
                "pred": pred, "target": expert, "rank_median": float(rank.median()),
                "top1": float((rank == 0).float().mean()),
                "langevin_drop": float(e0.mean() - e_end.mean()),
                "energy_gap": float(gap.mean()),
                "argmin_below_expert": float((gap > 0).float().mean())}

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        window = self.history(obs)
        return in_blocks(self.predict, self.ctx.policy_block, window, *self.acting_draws(len(obs)))

    def reset_episodes(self, n: int, streams: RolloutStreams) -> None:
        self.streams = streams
        self.history.reset()

    def acting_policy(self, mode: str | None = None) -> ActingPolicy:
        check_one_mode(self, mode)
        return ActingPolicy(self.act, self.device, reset=self.reset_episodes)

    # ---------------------------------------------------------------------------- state
    def acting_modules(self) -> dict:
        return {"model": self.model, "obs_norm": self.obs_norm, "act_norm": self.act_norm}

    def state_dict(self) -> dict:
        return {"step": self.step, "model": self.model.state_dict(), "opt": self.opt.state_dict(),
                "lr_sched": self.lr_sched.state_dict(), "obs_norm": self.obs_norm.state_dict(),
                "act_norm": self.act_norm.state_dict(),
                "buffer": buffer_state(self.buffer, self.gen)}

    def load_state_dict(self, state: dict) -> None:
        self.step = state["step"]
        self.model.load_state_dict(state["model"])
        self.opt.load_state_dict(state["opt"])
        self.lr_sched.load_state_dict(state["lr_sched"])
        self.obs_norm.load_state_dict(state["obs_norm"])
        self.act_norm.load_state_dict(state["act_norm"])
        load_buffer_state(self.buffer, self.gen, state["buffer"])
