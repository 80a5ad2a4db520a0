"""Shared fixtures: real configs and a couple of real original demos (built once per session)."""
from __future__ import annotations

import os

os.environ.setdefault("WANDB_MODE", "disabled")

import bimanual  # noqa: E402,F401  (first: pins the CPU numerics before numpy and torch load)
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from bimanual import native  # noqa: E402,F401  (torch and TorchRL before MuJoCo's renderer)
from bimanual.config import EnvConfig, load_env_config  # noqa: E402

pytest_plugins = ["train_runs"]  # the train.py tests' fixtures: `data`, `warm`


@pytest.fixture(scope="session")
def cfg() -> EnvConfig:
    return load_env_config("zero_noise")


@pytest.fixture(scope="session")
def demos(cfg):
    from bimanual.demos import generate_demos

    return generate_demos(cfg, [0, 1], progress=False)


@pytest.fixture(scope="session")
def smoke_data(tmp_path_factory, cfg):
    """The smoke experiment's data, generated once per session as `train.py experiment=smoke`
    generates it (2 + 2 zero-noise expert episodes, `ds/`, and their original demos,
    `orig/`). Tests never write into it: each module trains on its own copy
    (`helpers.copy_smoke_data`)."""
    from bimanual.demos import ensure_dataset

    root = tmp_path_factory.mktemp("smoke-data-shared")
    for split in ("train", "val"):
        ensure_dataset(cfg, split, 2, root / "ds", root / "orig", seed=0, workers=1, progress=False)
    return root


@pytest.fixture()
def rng():
    return np.random.default_rng(0)


@pytest.fixture()
def one_thread():
    """One torch thread and a fixed global seed for the duration of a training test."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
    torch.set_num_threads(n)
