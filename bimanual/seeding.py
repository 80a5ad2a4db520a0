"""Every random stream of the benchmark, derived from `SeedSequence([seed, purpose, *index])`.

One run seed feeds many consumers: the start states and noise of each evaluation, the
training rollouts of DAgger/GAIL, the expert datasets, network initialisation, minibatch
order and the policy's own sampling. Each consumer asks for its stream by *purpose* (a fixed
integer below) and index (evaluation k, round r, episode i), so no two consumers ever share
entropy: a training collection cannot replay an evaluation's start draws or noise, whatever
the seed. (The old scheme, `seed*1000 + k` for evaluations and `seed*100_003 + r` for DAgger,
gave identical streams for seed 0.)

Never add seeds arithmetically; add a purpose here instead.
"""
from __future__ import annotations

import enum
from typing import Iterable

import numpy as np
import torch


class Purpose(enum.IntEnum):
    EVALUATION = 1       # start-demo draws and per-simulation noise of evaluation k
    COLLECTION = 2       # training rollouts (DAgger round r, GAIL iteration r)
    DATASET = 3          # noise of expert dataset episode i (split, index, env)
    ORIGINAL_DEMO = 4    # start pose and lift of original demo (its own demo seed)
    NETWORK_INIT = 5     # torch's global generator while networks are built
    POLICY_SAMPLING = 6  # stochastic actions / diffusion noise during evaluation k
    MINIBATCH = 7        # minibatch order and training-time sampling


def _flat(index: Iterable) -> list[int]:
    out: list[int] = []
    for i in index:
        if isinstance(i, (list, tuple)):
            out += _flat(i)
        else:
            i = int(i)
            if i < 0:
                raise ValueError(f"seed stream indices must be >= 0, got {i}")
            out.append(i)
    return out


def stream(seed: int, purpose: Purpose, *index) -> np.random.SeedSequence:
    """The seed sequence of one consumer; `index` may hold ints or nested tuples of ints."""
    seed = int(seed)
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return np.random.SeedSequence([seed, int(Purpose(purpose)), *_flat(index)])


def generator(seed: int, purpose: Purpose, *index) -> np.random.Generator:
    return np.random.default_rng(stream(seed, purpose, *index))


def torch_seed(seed: int, purpose: Purpose, *index) -> int:
    """A 63-bit integer for `torch.manual_seed` / `torch.Generator.manual_seed`."""
    return int(stream(seed, purpose, *index).generate_state(1, np.uint64)[0] >> np.uint64(1))


def torch_generator(seed: int, purpose: Purpose, *index) -> torch.Generator:
    return torch.Generator().manual_seed(torch_seed(seed, purpose, *index))
