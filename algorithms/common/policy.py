"""The one acting-policy interface: a TensorDict module, `observation` in, `action` out.

Evaluation (`algorithms.common.evaluation`) and every collector (DAgger's beta mixture,
TorchRL collectors) call the same module. The simulation runs on the CPU and the networks on
`device`: the observation moves to the device once per step, the action moves back once.
Chunked policies keep their observation history and action queue inside `act` (see
`algorithms.common.chunking.ChunkExecutor`); `reset(n, seed)` starts n new episodes and gives
each its own random stream (`bimanual.seeding.RolloutStreams`): `seed` is either the list of
the n rollouts' seeds or one int from which rollout i's seed is derived. Either way rollout i
samples the same whether 1 or 100 episodes run beside it.

The networks see the rollouts in blocks of a fixed number of rows (`in_blocks`): a matrix
product's rounding for one row depends on how many rows it is computed with (BLAS picks its
kernels by shape), so without blocks rollout i's actions, and through contact dynamics its
whole episode, would change with the batch size.
"""
from __future__ import annotations

from typing import Callable, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from bimanual.seeding import RolloutStreams, row_seeds


def in_blocks(fn: Callable[..., torch.Tensor], rows: int, *tensors: torch.Tensor) -> torch.Tensor:
    """`fn(*tensors)` computed on blocks of exactly `rows` leading rows (the last block padded
    with zeros, the padding cut off again), so that every row goes through the same shapes at
    the same position whatever the batch size; `fn` must treat rows independently."""
    n = tensors[0].shape[0]
    if n == rows:
        return fn(*tensors)
    outs = []
    for r0 in range(0, n, rows):
        block = [t[r0:r0 + rows] for t in tensors]
        short = rows - block[0].shape[0]
        if short:
            block = [torch.cat([b, b.new_zeros((short, *b.shape[1:]))]) for b in block]
        outs.append(fn(*block)[:rows - short])
    return torch.cat(outs)


class ActingPolicy(TensorDictModuleBase):
    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, act: Callable[[torch.Tensor], torch.Tensor], device: torch.device,
                 reset: Callable[[int, RolloutStreams], None] | None = None):
        super().__init__()
        self._act = act        # (n, obs_dim) float32 on device -> (n, act_dim) on device
        self._reset = reset
        self.device = torch.device(device)
        self.streams = RolloutStreams([], self.device)  # until `reset` (or the first call)

    def reset(self, n: int, seed: int | Sequence[int] = 0) -> None:
        self.streams = RolloutStreams(row_seeds(seed, n), self.device)
        if self._reset is not None:
            self._reset(n, self.streams)

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation")
        batch = obs.shape[:-1]
        flat = obs.reshape(-1, obs.shape[-1]).to(self.device, torch.float32, non_blocking=True)
        if not len(self.streams):  # called before any reset (a TorchRL collector's first call)
            self.reset(flat.shape[0])
        action = self._act(flat)
        td.set("action", action.to(obs.device, torch.float32).reshape(*batch, action.shape[-1]))
        return td
