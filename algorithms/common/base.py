"""The surface every algorithm exposes to `train.py`.

`train.py` owns the schedule (when to evaluate), evaluation, checkpoints and logging; an
algorithm only knows how to train for a budget, act on a batch of observations, and save or
restore its whole state (networks, optimisers, random generators, data it collected).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import torch


def _no_progress(step: float) -> None:
    pass


@dataclass
class Context:
    """What an algorithm may use: the expert data, env factories, the run's seed streams, a
    logger and a progress callback."""

    dataset: Any  # bimanual.dataset.ExpertDataset
    env_cfg: Any  # bimanual.config.EnvConfig
    make_train_env: Callable[..., Any]  # (num_envs) -> BimanualEnv with expert labels
    seed: int
    log: Callable[[dict, int], None]  # per-step metrics
    progress: Callable[[float], None] = _no_progress  # training reached this step (fractional ok)

    def torch_generator(self, purpose, *index) -> torch.Generator:
        """A torch generator on the run's stream for `purpose` (`bimanual.seeding.Purpose`)."""
        from bimanual import seeding

        return seeding.torch_generator(self.seed, purpose, *index)

    def seed_stream(self, purpose, *index) -> np.random.SeedSequence:
        from bimanual import seeding

        return seeding.stream(self.seed, purpose, *index)


class Algorithm:
    name = "base"
    total_steps: int  # length of training in the algorithm's own unit (iterations, rounds)

    def __init__(self, cfg, ctx: Context):
        self.cfg = cfg
        self.ctx = ctx
        self.step = 0

    def train_until(self, step: int) -> None:
        """Advance training to `step` (<= total_steps)."""
        raise NotImplementedError

    def reset_policy(self, n: int, seed: int = 0) -> None:
        """Start n new episodes (chunked policies clear their queues); `seed` fixes any
        sampling the policy does during these episodes."""

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """(n, 36) observations -> (n, 18) actions; one network call for the batch."""
        raise NotImplementedError

    def state_dict(self) -> dict:
        raise NotImplementedError

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError


REGISTRY: dict[str, type[Algorithm]] = {}


def register(cls: type[Algorithm]) -> type[Algorithm]:
    REGISTRY[cls.name] = cls
    return cls


def build(name: str, cfg, ctx: Context) -> Algorithm:
    import importlib

    if name not in REGISTRY:
        try:
            importlib.import_module(f"algorithms.{name}")
        except ModuleNotFoundError:
            pass
    if name not in REGISTRY:
        raise ValueError(f"unknown algorithm {name!r}; available: {', '.join(sorted(REGISTRY))}")
    return REGISTRY[name](cfg, ctx)
