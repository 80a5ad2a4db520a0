"""What ACT and Diffusion Policy share: windowed expert data, min-max normalisation, epochs
of shuffled minibatches, and closed-loop execution of predicted chunks."""
from __future__ import annotations

import numpy as np
import torch

from algorithms.common.base import Algorithm
from algorithms.common.chunking import ChunkExecutor, MinMax, check_horizons, window_indices
from bimanual.seeding import Purpose


class ChunkedImitator(Algorithm):
    """Subclasses build `self.model` and implement `loss(obs_w, act_chunk)` and
    `predict(obs_w)` on normalised tensors (obs_w: (n, H, 36), chunks: (n, P, 18))."""

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        check_horizons(cfg.obs_horizon, cfg.action_horizon, cfg.pred_horizon)
        data = ctx.dataset.data
        self.obs = data["observation"].clone().float()
        self.actions = data["action"].clone().float()
        self.obs_idx, self.act_idx = window_indices(data["episode"], cfg.obs_horizon, cfg.pred_horizon)
        self.obs_norm = MinMax(self.obs.shape[1]).fit(self.obs)
        self.act_norm = MinMax(self.actions.shape[1]).fit(self.actions)
        self.gen = ctx.torch_generator(Purpose.MINIBATCH)
        self.total_steps = int(cfg.epochs)
        self.executor = ChunkExecutor(self._predict_raw, cfg.obs_horizon, cfg.action_horizon,
                                      cfg.pred_horizon, bool(cfg.get("temporal_ensemble", False)))

    # ------------------------------------------------------------------ to implement
    def loss(self, obs_w: torch.Tensor, act_chunk: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def predict(self, obs_w: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def after_update(self) -> None:
        """Hook after every optimiser step (EMA, LR schedule)."""

    # ---------------------------------------------------------------------- training
    def batches_per_epoch(self) -> int:
        n = -(-len(self.obs) // self.cfg.batch_size)
        cap = self.cfg.get("max_batches_per_epoch")
        return min(n, cap) if cap else n

    def train_until(self, step: int) -> None:
        cfg = self.cfg
        while self.step < step:
            self.model.train()
            perm = torch.randperm(len(self.obs), generator=self.gen)
            total, count = 0.0, 0
            nb = self.batches_per_epoch()
            for b in range(nb):
                idx = perm[b * cfg.batch_size:(b + 1) * cfg.batch_size]
                obs_w = self.obs_norm(self.obs[self.obs_idx[idx]])
                chunk = self.act_norm(self.actions[self.act_idx[idx]])
                loss = self.loss(obs_w, chunk)
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                self.opt.step()
                self.after_update()
                total += float(loss.detach())
                count += 1
                self.ctx.progress(self.step + (b + 1) / nb)
            self.step += 1
            self.ctx.log({"train/loss": total / max(count, 1)}, self.step)

    # ---------------------------------------------------------------------- acting
    @torch.no_grad()
    def _predict_raw(self, obs_window: torch.Tensor) -> np.ndarray:
        self.model.eval()
        chunk = self.predict(self.obs_norm(obs_window))
        return self.act_norm.inverse(chunk).numpy()

    def reset_policy(self, n: int, seed: int = 0) -> None:
        self.eval_gen = torch.Generator().manual_seed(seed)
        self.executor.reset(n)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.executor(obs)

    # ---------------------------------------------------------------------- state
    def state_dict(self) -> dict:
        return {"step": self.step, "model": self.model.state_dict(), "opt": self.opt.state_dict(),
                "obs_norm": self.obs_norm.state_dict(), "act_norm": self.act_norm.state_dict(),
                "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.step = state["step"]
        self.model.load_state_dict(state["model"])
        self.opt.load_state_dict(state["opt"])
        self.obs_norm.load_state_dict(state["obs_norm"])
        self.act_norm.load_state_dict(state["act_norm"])
        self.gen.set_state(state["gen"])
