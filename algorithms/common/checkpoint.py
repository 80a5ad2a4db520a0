"""Atomic checkpoints that hold data only.

Written to a temporary file, then renamed (a kill never leaves half a file). Read with
`weights_only=True`: a checkpoint or policy file holds tensors, numbers, strings, lists and
dicts, never code, so loading one that someone sent cannot run anything. The global RNG
states are stored in those types too; files from before that held numpy's state as an
array, which loads through an allowlist of numpy's array reconstruction alone."""
from __future__ import annotations

import os
import random
from pathlib import Path

import numpy as np
import torch

from bimanual.files import atomic_write


class CheckpointError(ValueError):
    """A checkpoint or policy file that cannot be read as data (damaged, or holding code)."""


# what files written before the RNG states were plain data need: numpy's array reconstruction
LEGACY_SAFE = [np.ndarray, np.dtype, np.dtypes.UInt32DType, np._core.multiarray._reconstruct]


def rng_state() -> dict:
    """Every global generator a run draws from, the CUDA devices' included (dropout masks on
    a GPU come from them; None on a machine without CUDA), as plain data."""
    name, key, pos, has_gauss, gauss = np.random.get_state()
    return {"torch": torch.get_rng_state(),
            "numpy": {"bit_generator": name, "key": torch.from_numpy(key.astype(np.int64)),
                      "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(gauss)},
            "python": random.getstate(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None}


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    saved = state["numpy"]
    if isinstance(saved, dict):
        saved = (saved["bit_generator"], saved["key"].numpy().astype(np.uint32), saved["pos"],
                 saved["has_gauss"], saved["cached_gaussian"])
    np.random.set_state(saved)
    random.setstate(state["python"])
    cuda = state.get("cuda")  # checkpoints from before it was saved: absent
    if cuda is not None and torch.cuda.is_available():
        if len(cuda) != torch.cuda.device_count():
            raise ValueError(f"the checkpoint holds the RNG state of {len(cuda)} CUDA devices, "
                             f"this machine has {torch.cuda.device_count()}: resume it with "
                             f"the same CUDA_VISIBLE_DEVICES")
        torch.cuda.set_rng_state_all(cuda)


def save(obj: dict, path: str | os.PathLike) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as tmp:
        torch.save(obj, tmp)


def load(path: str | os.PathLike) -> dict | None:
    path = Path(path)
    if not path.exists():
        return None
    # map to the CPU: a run trained on a GPU resumes or evaluates anywhere; each module's
    # load_state_dict then copies the tensors onto its own device
    try:
        with torch.serialization.safe_globals(LEGACY_SAFE):
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - unreadable for any reason: one line, no code run
        why = " ".join(str(err).split())
        if "weights_only" in why or "Unsupported global" in why:
            why = "it holds more than data (pickled code or objects), so it is not loaded"
        raise CheckpointError(f"{path} cannot be read ({why[:300]}); use a file this project "
                              f"wrote, or delete it to start the run again") from None
