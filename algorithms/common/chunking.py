"""Observation/action chunking shared by ACT and Diffusion Policy (as in the authors' reference
implementation).

Training windows: for transition t of an episode, the observation window is o[t-H+1 .. t]
(H = obs_horizon) and the target chunk a[t-H+1 .. t-H+P] (P = pred_horizon), both padded at
the episode's edges by repeating its first / last sample. At execution the policy predicts P
actions from the last H observations and executes rows H-1 .. H-1+A-1 (A = action_horizon):
the actions for the current step and the next A-1 ones.
"""
from __future__ import annotations

import torch


def window_indices(episode: torch.Tensor, obs_horizon: int, pred_horizon: int):
    """(N, H) observation and (N, P) action indices into the flat transitions, edge-padded
    within each episode. `episode` holds the episode id of every transition (contiguous)."""
    _, counts = torch.unique_consecutive(episode, return_counts=True)
    first_of = torch.cumsum(counts, 0) - counts
    starts = torch.repeat_interleave(first_of, counts)
    ends = torch.repeat_interleave(first_of + counts - 1, counts)
    idx = torch.arange(len(episode))
    first = (idx - (obs_horizon - 1)).unsqueeze(1)
    obs_idx = first + torch.arange(obs_horizon)
    act_idx = first + torch.arange(pred_horizon)
    lo, hi = starts.unsqueeze(1), ends.unsqueeze(1)
    return torch.maximum(torch.minimum(obs_idx, hi), lo), torch.maximum(torch.minimum(act_idx, hi), lo)


class ObservationHistory:
    """The last H observations of each rollout (the first one tiled at an episode's start)."""

    def __init__(self, h: int):
        self.h = h
        self.reset()

    def reset(self) -> None:
        self.window: torch.Tensor | None = None

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        """(n, obs) -> (n, H, obs), oldest first."""
        if self.window is None:
            self.window = obs.unsqueeze(1).repeat(1, self.h, 1)
        else:
            self.window = torch.cat([self.window[:, 1:], obs.unsqueeze(1)], dim=1)
        return self.window


class ChunkExecutor:
    """Runs a chunk predictor in closed loop for a batch of rollouts, on tensors.

    Keeps the last H observations of every rollout (the first one tiled at the start) and a
    queue of planned actions; when the queue runs dry it makes one network call for the whole
    batch and queues rows H-1 .. H-1+A-1. With `temporal_ensemble`, every step instead asks
    for a new chunk and averages all predictions made for the current step with weights
    exp(-k * i), i = 0 for the oldest prediction (ACT's temporal ensembling)."""

    def __init__(self, predict, obs_horizon: int, action_horizon: int, pred_horizon: int,
                 temporal_ensemble: bool = False, ensemble_k: float = 0.01):
        self.predict = predict  # (n, H, obs) tensor -> (n, P, act) tensor
        self.h, self.a, self.p = obs_horizon, action_horizon, pred_horizon
        self.ensemble, self.k = temporal_ensemble, ensemble_k
        self.calls = 0
        self.reset(0)

    def reset(self, n: int) -> None:
        self.history = ObservationHistory(self.h)
        self.queue: list[torch.Tensor] = []
        self.n = n
        self.t = 0
        self.past: list[tuple[int, torch.Tensor]] = []  # (step made, chunk) for ensembling

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        window = self.history(obs)
        if self.ensemble:
            chunk = self.predict(window)
            self.calls += 1
            self.past.append((self.t, chunk[:, self.h - 1:]))
            self.past = [(s, c) for s, c in self.past if self.t - s < c.shape[1]]
            preds = torch.stack([c[:, self.t - s] for s, c in self.past])  # oldest first
            w = torch.exp(-self.k * torch.arange(len(preds), dtype=preds.dtype,
                                                 device=preds.device))[:, None, None]
            self.t += 1
            return (preds * w).sum(0) / w.sum()
        if not self.queue:
            chunk = self.predict(window)
            self.calls += 1
            self.queue = [chunk[:, self.h - 1 + j] for j in range(self.a)]
        self.t += 1
        return self.queue.pop(0)
