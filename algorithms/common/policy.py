"""The one acting-policy interface: a TensorDict module, `observation` in, `action` out.

Evaluation (`algorithms.common.evaluation`) and every collector (DAgger's beta mixture,
TorchRL collectors) call the same module. The simulation runs on the CPU and the networks on
`device`: the observation moves to the device once per step, the action moves back once.
Chunked policies keep their observation history and action queue inside `act` (see
`algorithms.common.chunking.ChunkExecutor`); `reset(n, seed)` starts n new episodes and seeds
whatever sampling the policy does in them.
"""
from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class ActingPolicy(TensorDictModuleBase):
    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, act: Callable[[torch.Tensor], torch.Tensor], device: torch.device,
                 reset: Callable[[int, int], None] | None = None):
        super().__init__()
        self._act = act        # (n, obs_dim) float32 on device -> (n, act_dim) on device
        self._reset = reset
        self.device = torch.device(device)

    def reset(self, n: int, seed: int = 0) -> None:
        if self._reset is not None:
            self._reset(n, seed)

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation")
        batch = obs.shape[:-1]
        flat = obs.reshape(-1, obs.shape[-1]).to(self.device, torch.float32, non_blocking=True)
        action = self._act(flat)
        td.set("action", action.to(obs.device, torch.float32).reshape(*batch, action.shape[-1]))
        return td
