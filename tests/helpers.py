"""Small builders shared by the algorithm tests: a Context over any dataset, and a numpy
view of an algorithm's acting TensorDict module."""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from algorithms.common.base import Context, build


def context(dataset, log=None, seed=0, **kw) -> Context:
    data = dataset.data
    return Context(dataset=dataset, obs_dim=data["observation"].shape[1],
                   act_dim=data["action"].shape[1], seed=seed,
                   log=log or (lambda m, s: None), **kw)


def make(name: str, cfg: dict, ctx: Context):
    return build(dict(cfg, name=name), ctx)


class Actor:
    """Calls the algorithm's acting policy module on numpy observations (test convenience)."""

    def __init__(self, algo):
        self.policy = algo.policy()

    def reset(self, n: int, seed: int = 0) -> None:
        self.policy.reset(n, seed)

    def __call__(self, obs) -> np.ndarray:
        obs = torch.as_tensor(np.asarray(obs), dtype=torch.float32)
        return self.policy(TensorDict({"observation": obs}, [obs.shape[0]]))["action"].numpy()


def repeated_actions(algo, obs, steps: int, seed: int = 0) -> np.ndarray:
    """(steps, n, act) actions of a fresh set of n episodes fed the same observations."""
    actor = Actor(algo)
    actor.reset(len(obs), seed=seed)
    return np.stack([actor(obs) for _ in range(steps)])
