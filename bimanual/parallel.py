"""n simulations stepped by several processes, seen as one batch [n].

`make_env(..., num_envs=n, workers=w)` builds this: TorchRL's `ParallelEnv` of w batched
`BimanualEnv`s of n / w simulations each (their physics runs in the worker processes, the
policy in the caller's), presented with the interface the evaluation uses: `n`, `reseed`,
`reset`, `step`, `counters`, `close`, and the specs. The workers start once and live until
`close()`. Each worker steps its own share, rows `part * n / w` on: `reseed(seed_sequence)`
sends every worker the same sequence and each simulation takes the streams of its row in the
whole batch, so a split batch draws exactly what one process of the same n draws.

It pays only where the caller and every worker have a core of their own: the env steps in
lockstep with the policy, and TorchRL's ParallelEnv waits for its workers by spinning on
shared memory. On a 2-core machine it is slower than one process (`make bench`:
`eval_scaling_2_over_1`); there the batched env in one process is the fast path.
"""
from __future__ import annotations

import functools
from typing import Callable

import numpy as np
from tensordict import TensorDictBase
from torchrl.envs import ParallelEnv


def _share(factory: Callable[..., object], num_envs: int, part: int):
    env = factory(num_envs=num_envs)
    env.first_row = part * num_envs
    return env


class SplitEnv:
    def __init__(self, factory: Callable[..., object], n: int, workers: int):
        if workers < 1 or n % workers:
            raise ValueError(f"{n} simulations cannot be split evenly over {workers} workers: "
                             f"make the number of rollouts a multiple of the workers")
        self.n, self.workers, self.per_worker = n, workers, n // workers
        self.penv = ParallelEnv(workers, [functools.partial(_share, factory, self.per_worker, w)
                                          for w in range(workers)])
        self.penv.start()
        self.observation_spec = self.penv.observation_spec
        self.action_spec = self.penv.action_spec

    def reseed(self, seed: np.random.SeedSequence) -> None:
        self.penv.reseed(seed)

    def reset(self) -> TensorDictBase:
        return self.penv.reset().reshape(self.n)

    def step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.penv.step(tensordict.reshape(self.workers, self.per_worker)).reshape(self.n)

    def counters(self) -> dict[str, int]:
        parts = self.penv.counters()
        return {k: sum(p[k] for p in parts) for k in parts[0]}

    def close(self) -> None:
        if not self.penv.is_closed:
            self.penv.close()
