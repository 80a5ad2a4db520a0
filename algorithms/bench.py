"""`make bench` (policies): inference ms per call at batch 1 and 10, training samples/s.

Every algorithm is built from its own config in `conf/algo/` (the paper's settings) on a
synthetic dataset of the real shapes; one thread, as on the evaluation workers. Writes
outputs/bench/policies.json with the SPEC §8 targets beside the figures.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from algorithms.common.base import Context, build
from bimanual.bench import machine, write_report

os.environ.setdefault("TQDM_DISABLE", "1")

CONF = Path(__file__).resolve().parents[1] / "conf" / "algo"
TARGETS_MS_BATCH1 = {"bc": 0.2, "act": 2.0, "diffusion_ddpm100": 250.0, "diffusion_ddim10": 30.0,
                     "dagger": 0.2}


class SyntheticDataset:
    """Random transitions with the real shapes (observation 36, action 18, episodes)."""

    def __init__(self, n_eps=20, length=200):
        g = torch.Generator().manual_seed(0)
        n = n_eps * length
        self.data = TensorDict({"observation": torch.randn(n, 36, generator=g),
                                "action": torch.randn(n, 18, generator=g),
                                "episode": torch.arange(n_eps).repeat_interleave(length)}, [n])


def _algo(name: str, **over):
    cfg = OmegaConf.load(CONF / f"{name}.yaml")
    cfg.pop("smoke", None)
    for k, v in over.items():
        cfg[k] = v
    ctx = Context(dataset=SyntheticDataset(), env_cfg=None, make_train_env=None, seed=0,
                  log=lambda m, s: None)
    return build(name, cfg, ctx), cfg


def _time(fn, min_time=1.0, min_calls=3) -> float:
    fn()  # warm-up
    n, t0 = 0, time.perf_counter()
    while n < min_calls or time.perf_counter() - t0 < min_time:
        fn()
        n += 1
    return (time.perf_counter() - t0) / n


def inference(name: str, label: str, batch: int, **over) -> float:
    algo, cfg = _algo(name, **over)
    obs = np.random.default_rng(0).normal(size=(batch, 36))
    if "obs_horizon" in cfg:  # one network call predicts one chunk
        window = torch.as_tensor(np.repeat(obs[:, None], cfg.obs_horizon, 1), dtype=torch.float32)
        algo.reset_policy(batch)
        return _time(lambda: algo._predict_raw(window)) * 1e3
    algo.reset_policy(batch)
    return _time(lambda: algo.act(obs)) * 1e3


def training_rate(name: str, **over) -> float:
    """Training samples (transitions or windows) per second."""
    algo, cfg = _algo(name, **over)
    if name in ("bc",):
        t = _time(lambda: algo.train_until(algo.step + 10), min_time=2.0)
        return 10 * cfg.batch_size / t
    if name in ("act", "diffusion"):
        nb = 3 if name == "act" else 1
        algo.cfg.max_batches_per_epoch = nb
        t = _time(lambda: algo.train_until(algo.step + 1), min_time=2.0, min_calls=1)
        return nb * cfg.batch_size / t
    raise ValueError(name)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/policies.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    cases = {"bc": ("bc", {}), "act": ("act", {}),
             "diffusion_ddpm100": ("diffusion", {"inference": "ddpm"}),
             "diffusion_ddim10": ("diffusion", {"inference": "ddim", "inference_steps": 10})}
    res = {}
    for label, (name, over) in cases.items():
        res[label] = {f"ms_per_call_batch{b}": round(inference(name, label, b, **over), 4)
                      for b in (1, 10)}
        print(label, res[label], flush=True)
    for name in ("bc", "act", "diffusion"):
        res.setdefault(name, {})["train_samples_per_s"] = round(training_rate(name), 1)
        print(name, "train samples/s", res[name]["train_samples_per_s"], flush=True)
    report = {"results": res, "targets_ms_per_call_batch1": TARGETS_MS_BATCH1,
              "meets_targets": {k: res[k]["ms_per_call_batch1"] <= v
                                for k, v in TARGETS_MS_BATCH1.items() if k in res},
              "machine": machine(),
              "note": "chunked policies: one call predicts a whole chunk (executed over 4 steps)"}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
