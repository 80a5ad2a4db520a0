"""What ACT and Diffusion Policy share: windowed expert data in a replay buffer, min-max
normalisation, epochs of shuffled minibatches, and closed-loop execution of predicted chunks
inside the acting policy module."""
from __future__ import annotations

import torch

from algorithms.common.base import Algorithm, check_one_mode
from algorithms.common.chunking import ChunkExecutor, window_indices
from algorithms.common.data import GatherWindows, buffer_state, load_buffer_state, window_buffer
from algorithms.common.normalizers import MinMax
from algorithms.common.policy import ActingPolicy, in_blocks
from algorithms.config.chunked import ChunkedConfig
from bimanual.seeding import Purpose, RolloutStreams


class ChunkedImitator(Algorithm):
    """Subclasses build `self.model` and `self.opt` and implement `loss(obs_w, act_chunk)`
    and `predict(obs_w)` on normalised tensors (obs_w: (n, H, obs), chunks: (n, P, act))."""

    unit = "epochs"
    temporal_ensemble = False
    ensemble_k = 0.01

    def __init__(self, cfg: ChunkedConfig, ctx):
        super().__init__(cfg, ctx)
        data = ctx.dataset.data
        obs, actions = data["observation"].float(), data["action"].float()
        obs_idx, act_idx = window_indices(data["episode"], cfg.obs_horizon, cfg.pred_horizon)
        self.obs_norm = MinMax(ctx.obs_dim).fit(obs).to(self.device)
        self.act_norm = MinMax(ctx.act_dim).fit(actions).to(self.device)
        self.gen = ctx.torch_generator(Purpose.MINIBATCH)
        self.streams = RolloutStreams([], self.device)  # the acting rollouts' own (see `reset_episodes`)
        self.windows = GatherWindows(obs, actions, obs_idx, act_idx)
        self.buffer = window_buffer(self.windows, cfg.batch_size, self.gen)
        self.n_windows = len(obs_idx)
        self.total_steps = int(cfg.epochs)
        self.executor = ChunkExecutor(self._predict_raw, cfg.obs_horizon, cfg.action_horizon,
                                      cfg.pred_horizon, self.temporal_ensemble, self.ensemble_k)

    # ------------------------------------------------------------------ to implement
    def loss(self, obs_w: torch.Tensor, act_chunk: torch.Tensor) -> dict[str, torch.Tensor]:
        """{"loss": what is minimised, and any terms of it to log}."""
        raise NotImplementedError

    def heldout_terms(self, obs_w: torch.Tensor, act_chunk: torch.Tensor,
                      generator: torch.Generator) -> dict:
        """The held-out loss (normalised windows): {"loss", "baseline_loss", diagnostics}."""
        raise NotImplementedError

    def predict(self, obs_w: torch.Tensor, noise: torch.Tensor | None = None) -> torch.Tensor:
        """`noise`: the rows' `acting_noise` (None: drawn here from the acting streams)."""
        raise NotImplementedError

    def acting_noise(self, n: int) -> torch.Tensor | None:
        """The random draws `predict` needs for n rollouts, from their own streams (None: it
        needs none)."""
        return None

    def after_update(self) -> None:
        """Hook after every optimiser step (EMA, LR schedule)."""

    # ---------------------------------------------------------------------- training
    def batches_per_epoch(self) -> int:
        n = -(-self.n_windows // self.cfg.batch_size)
        cap = self.cfg.max_batches_per_epoch
        return min(n, cap) if cap else n

    def train_until(self, step: int) -> None:
        while self.step < step:
            self.model.train()
            totals, nb = {}, self.batches_per_epoch()
            for b in range(nb):
                batch = self.buffer.sample().to(self.device)
                obs_w = self.obs_norm(batch["obs_window"])
                chunk = self.act_norm(batch["action_chunk"])
                with self.ctx.autocast():
                    terms = self.loss(obs_w, chunk)
                self.opt.zero_grad(set_to_none=True)
                terms["loss"].backward()
                self.opt.step()
                self.after_update()
                for k, v in terms.items():  # summed on the device: read once per epoch
                    totals[k] = totals.get(k, 0.0) + v.detach()
                self.ctx.progress(self.step + (b + 1) / nb)
            self.step += 1
            self.ctx.log({f"train/{k}": float(v) / max(nb, 1) for k, v in totals.items()}, self.step)

    def randn(self, shape, generator: torch.Generator) -> torch.Tensor:
        """Standard normal samples drawn on the CPU generator, moved to the device."""
        return torch.randn(shape, generator=generator).to(self.device)

    # ---------------------------------------------------------------------- acting
    def _predict_raw(self, obs_window: torch.Tensor) -> torch.Tensor:
        self.model.eval()
        with torch.inference_mode():  # no autograd bookkeeping (version counters, views)
            obs_w = self.obs_norm(obs_window)
            noise = self.acting_noise(obs_w.shape[0])
            args = (obs_w,) if noise is None else (obs_w, noise)
            chunk = self.act_norm.inverse(in_blocks(self.predict, self.ctx.policy_block, *args).float())
        return chunk.clone()  # an ordinary tensor: callers may write into what they get

    def heldout(self, data, rows, streams, generator) -> dict:
        """Held-out windows: the loss terms, and the executed rows of the chunk the acting
        path predicts (at its inference settings) against the expert's actions for them."""
        cfg = self.cfg
        obs_idx, act_idx = window_indices(data["episode"], cfg.obs_horizon, cfg.pred_horizon)
        obs_w = data["observation"].float()[obs_idx[rows]].to(self.device)
        chunk = data["action"].float()[act_idx[rows]].to(self.device)
        self.model.eval()
        out = self.heldout_terms(self.obs_norm(obs_w), self.act_norm(chunk), generator)
        saved, self.streams = self.streams, streams
        try:
            with torch.inference_mode():
                w = self.obs_norm(obs_w)
                pred = self.act_norm.inverse(self.predict(w, self.acting_noise(len(w))).float())
        finally:
            self.streams = saved
        executed = slice(cfg.obs_horizon - 1, cfg.obs_horizon - 1 + cfg.action_horizon)
        return {**out, "pred": pred[:, executed].clone(), "target": chunk[:, executed]}

    def reset_episodes(self, n: int, streams: RolloutStreams) -> None:
        self.streams = streams
        self.executor.reset(n)

    def acting_policy(self, mode: str | None = None) -> ActingPolicy:
        check_one_mode(self, mode)
        return ActingPolicy(self.executor, self.device, reset=self.reset_episodes)

    # ---------------------------------------------------------------------- state
    def acting_modules(self) -> dict:
        return {"model": self.model, "obs_norm": self.obs_norm, "act_norm": self.act_norm}

    def state_dict(self) -> dict:
        return {"step": self.step, "model": self.model.state_dict(), "opt": self.opt.state_dict(),
                "obs_norm": self.obs_norm.state_dict(), "act_norm": self.act_norm.state_dict(),
                "buffer": buffer_state(self.buffer, self.gen)}

    def load_state_dict(self, state: dict) -> None:
        self.step = state["step"]
        self.model.load_state_dict(state["model"])
        self.opt.load_state_dict(state["opt"])
        self.obs_norm.load_state_dict(state["obs_norm"])
        self.act_norm.load_state_dict(state["act_norm"])
        load_buffer_state(self.buffer, self.gen, state["buffer"])
