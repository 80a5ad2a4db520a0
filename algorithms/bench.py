"""`make bench` (policies): inference ms per call at batch 1 and 10, training samples/s.

Every algorithm is built from its own config in `conf/algo/` + `conf/budget/paper/` (the
paper's settings) on a synthetic dataset of the real shapes, on `--device` (auto: CUDA when
available; on CPU one thread, as on the evaluation workers). Writes
outputs/bench/policies.json with the device and the SPEC §8 targets beside the figures.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from algorithms.common.base import Context, build
from bimanual.bench import machine, write_report

os.environ.setdefault("TQDM_DISABLE", "1")

CONF = Path(__file__).resolve().parents[1] / "conf"
TARGETS_MS_BATCH1 = {"bc": 0.2, "act": 2.0, "diffusion_ddpm100": 250.0, "diffusion_ddim10": 30.0,
                     "dagger": 0.2, "ibc": 2000.0}  # IBC: 512 samples x 100 Langevin steps


class SyntheticDataset:
    """Random transitions with the real shapes (observation 36, action 18, episodes)."""

    def __init__(self, n_eps=20, length=200):
        g = torch.Generator().manual_seed(0)
        n = n_eps * length
        self.data = TensorDict({"observation": torch.randn(n, 36, generator=g),
                                "action": torch.randn(n, 18, generator=g),
                                "episode": torch.arange(n_eps).repeat_interleave(length)}, [n])


def _algo(name: str, device: torch.device, **over):
    cfg = OmegaConf.merge(OmegaConf.load(CONF / "algo" / f"{name}.yaml"),
                          OmegaConf.load(CONF / "budget" / "paper" / f"{name}.yaml"), over)
    data = SyntheticDataset()
    ctx = Context(dataset=data, obs_dim=data.data["observation"].shape[1],
                  act_dim=data.data["action"].shape[1], seed=0, device=device)
    algo = build(cfg, ctx)
    return algo, algo.cfg


def _time(fn, min_time=1.0, min_calls=3) -> float:
    fn()  # warm-up
    n, t0 = 0, time.perf_counter()
    while n < min_calls or time.perf_counter() - t0 < min_time:
        fn()
        n += 1
    return (time.perf_counter() - t0) / n


def _sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def inference(name: str, device: torch.device, batch: int, **over) -> float:
    """ms per network call through the acting policy (one call predicts a whole chunk)."""
    algo, cfg = _algo(name, device, **over)
    obs = torch.randn(batch, 36, generator=torch.Generator().manual_seed(0))
    policy = algo.policy()
    td = TensorDict({"observation": obs}, [batch])
    policy.reset(batch, 0)

    def call():
        if hasattr(algo, "executor"):
            algo.executor.queue = []  # force one network call per timed call
        policy(td)
        _sync(device)
    return _time(call) * 1e3


def training_rate(name: str, device: torch.device, **over) -> float:
    """Training samples (transitions or windows) per second."""
    algo, cfg = _algo(name, device, **over)
    if name == "bc":
        t = _time(lambda: (algo.train_until(algo.step + 10), _sync(device)), min_time=2.0)
        return 10 * cfg.batch_size / t
    if name in ("act", "diffusion"):
        nb = 3 if name == "act" else 1
        algo.cfg.max_batches_per_epoch = nb
        t = _time(lambda: (algo.train_until(algo.step + 1), _sync(device)), min_time=2.0,
                  min_calls=1)
        return nb * cfg.batch_size / t
    if name == "ibc":  # one step = the Langevin chains of its counter-examples + the update
        t = _time(lambda: (algo.train_until(algo.step + 1), _sync(device)), min_time=2.0,
                  min_calls=1)
        return cfg.batch_size / t
    raise ValueError(name)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/policies.json")
    p.add_argument("--device", default="auto", help="auto | cpu | cuda[:N]")
    p.add_argument("--only", default=None, help="comma-separated cases (default: all)")
    args = p.parse_args(argv)
    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available()
                          else ("cpu" if args.device == "auto" else args.device))
    if device.type == "cpu":
        torch.set_num_threads(1)
    cases = {"bc": ("bc", {}), "act": ("act", {}),
             "diffusion_ddpm100": ("diffusion", {"inference": "ddpm"}),
             "diffusion_ddim10": ("diffusion", {"inference": "ddim", "inference_steps": 10}),
             "ibc": ("ibc", {})}
    only = set(args.only.split(",")) if args.only else None
    res = {}
    for label, (name, over) in cases.items():
        if only and label not in only:
            continue
        res[label] = {f"ms_per_call_batch{b}": round(inference(name, device, b, **over), 4)
                      for b in (1, 10)}
        print(label, res[label], flush=True)
    for name in ("bc", "act", "diffusion", "ibc"):
        if only and name not in only:
            continue
        res.setdefault(name, {})["train_samples_per_s"] = round(training_rate(name, device), 1)
        print(name, "train samples/s", res[name]["train_samples_per_s"], flush=True)
    report = {"results": res, "device": str(device),
              "device_name": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
              "targets_ms_per_call_batch1 (CPU)": TARGETS_MS_BATCH1,
              "meets_targets": {k: res[k]["ms_per_call_batch1"] <= v
                                for k, v in TARGETS_MS_BATCH1.items()
                                if k in res and "ms_per_call_batch1" in res[k]},
              "machine": machine(),
              "note": "chunked policies: one call predicts a whole chunk (executed over 4 steps); "
                      "IBC: one call is one decision (512 samples x 100 Langevin steps)"}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
