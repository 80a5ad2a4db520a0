"""Small builders shared by the algorithm tests: a Context over any dataset, and a numpy
view of an algorithm's acting TensorDict module."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from algorithms.common.base import Context, build
from algorithms.config import algo_config

ROOT = Path(__file__).resolve().parents[1]


def train(args, data, timeout=300, wait=True):
    """`train.py experiment=smoke` with its data under `data`; Hydra flags (`-m`) go first."""
    flags = [a for a in args if a.startswith("-")]
    cmd = [sys.executable, str(ROOT / "train.py"), *flags, "experiment=smoke",
           f"data.root={data}/ds", f"data.originals={data}/orig",
           *[a for a in args if not a.startswith("-")]]
    env = dict(os.environ, WANDB_MODE="disabled", MUJOCO_GL="egl")
    if not wait:
        return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


def copy_smoke_data(shared: Path, dest: Path) -> Path:
    """A private copy of the session's smoke data (the `smoke_data` fixture) at `dest`, laid
    out as `train()` reads it: cheaper than generating it again, and nothing a test does to
    its copy reaches another test."""
    shutil.copytree(shared, dest, dirs_exist_ok=True)
    return dest


def context(dataset, log=None, seed=0, **kw) -> Context:
    data = dataset.data
    return Context(dataset=dataset, obs_dim=data["observation"].shape[1],
                   act_dim=data["action"].shape[1], seed=seed,
                   log=log or (lambda m, s: None), **kw)


def make(name: str, cfg: dict, ctx: Context):
    """`name` at its paper settings, with `cfg` changed."""
    return build(algo_config(name, "paper", **{k: v for k, v in cfg.items() if k != "name"}), ctx)


class Actor:
    """Calls the algorithm's acting policy module on numpy observations (test convenience)."""

    def __init__(self, algo):
        self.policy = algo.acting_policy()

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
