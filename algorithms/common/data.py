"""Expert and collected data through TorchRL replay buffers.

- `transition_buffer`: the expert transitions (observation, action) in
  a `TensorStorage`; `replacement=True` draws i.i.d. minibatches (BC), `False` draws
  shuffled epochs without replacement (`SamplerWithoutReplacement`).
- `window_buffer`: chunked policies sample window *indices* without replacement; a transform
  gathers the edge-padded observation windows and action chunks (`chunking.window_indices`).
- `aggregate_buffer`: DAgger's growing aggregate (`LazyTensorStorage`, `extend` per round).

Storages stay on the CPU (the generators are CPU generators, so every device samples the
same indices); consumers move each sampled batch to the training device in one copy.
Sampling is seeded by the buffer's generator. `sample_minibatches(rb, k)` draws k minibatches
in one call (one index draw split in k): the same distribution as k calls (i.i.d. with
replacement, consecutive slices of the permutation without), at a fraction of TorchRL's
per-call cost. `buffer_state` / `load_buffer_state` checkpoint the sampler, the generator and
(for collected data) the stored transitions, so a resumed run samples exactly what an
uninterrupted one would have.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict
from torchrl.data import (LazyTensorStorage, RandomSampler, SamplerWithoutReplacement,
                          TensorDictReplayBuffer, TensorStorage)


def transition_buffer(data, keys, generator: torch.Generator,
                      replacement: bool) -> TensorDictReplayBuffer:
    td = TensorDict({k: data[k].float() for k in keys}, [len(data[keys[0]])])
    sampler = RandomSampler() if replacement else SamplerWithoutReplacement()
    return TensorDictReplayBuffer(storage=TensorStorage(td), sampler=sampler, generator=generator)


class GatherWindows:
    """Replay-buffer transform: sampled window indices -> `obs_window` (B, H, obs) and
    `action_chunk` (B, P, act), gathered from the flat transitions."""

    def __init__(self, obs, actions, obs_idx, act_idx):
        self.obs, self.actions, self.obs_idx, self.act_idx = obs, actions, obs_idx, act_idx

    def __call__(self, td):
        i = td["window"]
        return td.set("obs_window", self.obs[self.obs_idx[i]]).set(
            "action_chunk", self.actions[self.act_idx[i]])


    def __len__(self) -> int:
        return len(self.obs_idx)


def window_buffer(windows: GatherWindows, batch_size: int,
                  generator: torch.Generator) -> TensorDictReplayBuffer:
    n = len(windows)
    index = TensorDict({"window": torch.arange(n)}, [n])
    return TensorDictReplayBuffer(storage=TensorStorage(index), sampler=SamplerWithoutReplacement(),
                                  batch_size=batch_size, generator=generator, transform=windows)


def aggregate_buffer(max_size: int, generator: torch.Generator) -> TensorDictReplayBuffer:
    return TensorDictReplayBuffer(storage=LazyTensorStorage(max_size),
                                  sampler=SamplerWithoutReplacement(), generator=generator)


def sample_minibatches(rb: TensorDictReplayBuffer, k: int, batch_size: int,
                       device: torch.device) -> list:
    """k minibatches of `batch_size` from one draw, moved to `device` in one copy (the last
    may be short at an epoch's end without replacement)."""
    return list(rb.sample(k * batch_size).to(device).split(batch_size))


def buffer_state(rb: TensorDictReplayBuffer, generator: torch.Generator,
                 with_data: bool = False) -> dict:
    """The buffer's sampler and generator and, `with_data`, its rows as plain tensors (a
    checkpoint holds data only: `algorithms.common.checkpoint`)."""
    state = {"sampler": rb._sampler.state_dict(), "generator": generator.get_state()}
    if with_data:
        state["data"] = rb[:len(rb)].cpu().to_dict() if len(rb) else None
        state["rows"] = len(rb)
    return state


def load_buffer_state(rb: TensorDictReplayBuffer, generator: torch.Generator, state: dict) -> None:
    if state.get("data") is not None:
        data = state["data"]
        if isinstance(data, dict):
            from tensordict import TensorDict

            data = TensorDict(data, batch_size=[state["rows"]])
        rb.empty()
        rb.extend(data)
    rb._sampler.load_state_dict(state["sampler"])
    generator.set_state(state["generator"])
