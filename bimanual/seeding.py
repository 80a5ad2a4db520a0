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
from typing import Iterable, Sequence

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
    VALIDATION = 8       # stochastic acting and loss samples on held-out data at evaluation k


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


# The layout of the draws above. 2: every simulation of a batch draws its start, its noise and
# its policy's samples from a stream of its own (rollout i is the same whatever the batch size
# or the number of processes). 1 (unrecorded): draws were taken over the whole batch.
SCHEME = 2


def row_seeds(seed: int | Sequence[int], n: int) -> list[int]:
    """n per-rollout torch seeds: `seed` itself when it is already a list of n, else rollout
    i's seed is drawn from `SeedSequence([seed, i])` (so it does not depend on n)."""
    if isinstance(seed, (list, tuple)):
        if len(seed) != n:
            raise ValueError(f"{len(seed)} rollout seeds given for a batch of {n}")
        return [int(s) for s in seed]
    return [int(np.random.SeedSequence([int(seed), i]).generate_state(1, np.uint64)[0]
                >> np.uint64(1)) for i in range(n)]


def rollout_seeds(seed: int, purpose: Purpose, index: int, n: int) -> list[int]:
    """The torch seeds of rollouts 0..n-1 of consumer (purpose, index): (seed, purpose, index, i)."""
    return [torch_seed(seed, purpose, index, i) for i in range(n)]


class RolloutStreams:
    """One torch generator per rollout of a batch, so that a rollout's samples never depend on
    which or how many rollouts run beside it.

    A draw is one call per rollout (a Python loop over n generators, each drawing all it
    needs at once: a step's Gaussian noise, a whole Langevin chain, a denoising run), stacked
    into one (n, ...) tensor. The draws are made on the CPU and moved to `device` in one copy,
    so a policy samples the same numbers on any device; on CUDA the stack is pinned so that
    the copy does not stall the host."""

    def __init__(self, seeds: Sequence[int], device: torch.device | str = "cpu"):
        self.gens = [torch.Generator().manual_seed(int(s)) for s in seeds]
        self.device = torch.device(device)

    def __len__(self) -> int:
        return len(self.gens)

    def _move(self, x: torch.Tensor) -> torch.Tensor:
        if self.device.type == "cpu":
            return x
        if self.device.type == "cuda":
            x = x.pin_memory()
        return x.to(self.device, non_blocking=True)

    def normal(self, *shape: int, dtype=torch.float32) -> torch.Tensor:
        """(n, *shape) standard normal: each rollout's one draw of `shape`."""
        return self._move(torch.stack([torch.randn(shape, generator=g, dtype=dtype)
                                       for g in self.gens]))

    def normal_sequence(self, count: int, *shape: int, dtype=torch.float32) -> torch.Tensor:
        """(n, count, *shape): each rollout's next `count` draws of `shape`, one after another
        (the draws a loop of `count` separate `normal(*shape)` calls would give)."""
        return self._move(torch.stack([
            torch.stack([torch.randn(shape, generator=g, dtype=dtype) for _ in range(count)])
            for g in self.gens]))

    STEP_BLOCK = 64  # per-step draws are taken this many steps at a time

    def step_normal(self, dim: int) -> torch.Tensor:
        """(n, dim) standard normal for one step: each rollout draws `STEP_BLOCK` steps' worth
        at once and hands them out one step at a time, so a step costs one slice, not a loop
        over the rollouts (rollout i's values still come from its stream alone)."""
        buf = getattr(self, "_steps", None)
        if buf is None or self._next == buf.shape[1] or buf.shape[2] != dim:
            self._steps, self._next = self.normal(self.STEP_BLOCK, dim), 0
        self._next += 1
        return self._steps[:, self._next - 1]

    def uniform(self, lo: float, hi: float, *shape: int) -> torch.Tensor:
        """(n, *shape) uniform on [lo, hi)."""
        u = torch.stack([torch.rand(shape, generator=g) for g in self.gens])
        return self._move(lo + (hi - lo) * u)

    def check(self, n: int) -> None:
        if n != len(self.gens):
            raise ValueError(f"the policy was reset for {len(self.gens)} rollouts but is asked "
                             f"for {n} actions: call policy.reset(n, seed) with the batch size")
