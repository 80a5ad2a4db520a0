"""Shared fixtures: real configs and a couple of real original demos (built once per session)."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("WANDB_MODE", "disabled")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402,F401  (torch before MuJoCo's renderer)

from bimanual.config import EnvConfig, load_env_config  # noqa: E402


@pytest.fixture(scope="session")
def cfg() -> EnvConfig:
    return load_env_config("zero_noise")


@pytest.fixture(scope="session")
def demos(cfg):
    from bimanual.demos import generate_demos

    return generate_demos(cfg, [0, 1], progress=False)


@pytest.fixture()
def rng():
    return np.random.default_rng(0)
