"""How a run computes: its floating-point precision, determinism flags and the device record.

`precision` (config) is one choice for the whole run:
- `32`: fp32 everywhere; on CUDA TF32 is off for matmuls and cuDNN convolutions, so a GPU
  computes what the acting path (fp32) expects;
- `tf32`: fp32 storage, TF32 tensor-core matmuls and convolutions on CUDA (faster, ~1e-3
  relative error per product; a CPU ignores it);
- `bf16`: `torch.autocast` to bfloat16 in training where an algorithm allows it (acting
  stays fp32).

Deterministic kernels are always requested on CUDA (`cudnn.deterministic`, no cuDNN
benchmark autotuning, `use_deterministic_algorithms(warn_only=True)` and the cuBLAS workspace
setting it needs), so a same-seed run on one GPU repeats itself; an op without a
deterministic kernel warns instead of failing. The choice is recorded with the run.
"""
from __future__ import annotations

import os
import platform

import torch

from algorithms.common.run_settings import DEVICES, PRECISIONS, ConfigError


def resolve_device(name: str) -> torch.device:
    """`auto` = CUDA when available, else CPU; an unavailable CUDA device is an error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError as err:
        raise ConfigError(f"device={name!r} is not a device; valid: {DEVICES}") from err
    if dev.type not in ("cpu", "cuda"):
        raise ConfigError(f"device={name!r}; valid: {DEVICES}")
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"device={name} but this machine has no CUDA device; use device=cpu "
                              f"or device=auto")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ConfigError(f"device={name} but only {torch.cuda.device_count()} CUDA device(s)")
    return dev


def configure(device: torch.device, precision: str) -> dict:
    """Set the process's numerics for a run on `device`; returns the record to store."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision={precision!r}; valid: {', '.join(PRECISIONS)}")
    # must be set before the first cuBLAS call of the process (harmless on a CPU)
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    tf32 = precision == "tf32"
    torch.backends.cuda.matmul.allow_tf32 = tf32
    torch.backends.cudnn.allow_tf32 = tf32
    torch.set_float32_matmul_precision("high" if tf32 else "highest")
    torch.backends.cudnn.deterministic = True
    torch.backends.cudnn.benchmark = False
    torch.use_deterministic_algorithms(True, warn_only=True)
    return {"precision": precision, "tf32": tf32, "deterministic_algorithms": True,
            "cublas_workspace_config": os.environ["CUBLAS_WORKSPACE_CONFIG"]}


def device_record(device: torch.device) -> dict:
    """What computed a result: the device, and for a GPU its name and the CUDA and cuDNN
    versions (a re-evaluation elsewhere is then explained, not taken for a bug)."""
    device = torch.device(device)
    if device.type == "cuda":
        index = device.index if device.index is not None else torch.cuda.current_device()
        return {"type": "cuda", "name": torch.cuda.get_device_name(index),
                "cuda": torch.version.cuda, "cudnn": torch.backends.cudnn.version()}
    return {"type": device.type, "name": platform.processor() or platform.machine(),
            "cuda": None, "cudnn": None}


def device_difference(stored: dict | None, current: dict) -> list[str]:
    """Why a result made on `stored` may differ on `current` ([] when the same kind)."""
    if not stored:
        return []
    keys = ("type", "name", "cuda", "cudnn")
    if all(stored.get(k) == current.get(k) for k in keys):
        return []
    return [f"it was evaluated on {stored.get('type')} ({stored.get('name')}, CUDA "
            f"{stored.get('cuda')}, cuDNN {stored.get('cudnn')}), this on {current.get('type')} "
            f"({current.get('name')}): other kernels round differently"]
