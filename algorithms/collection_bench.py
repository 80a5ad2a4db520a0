"""`make bench` (collection): env steps/s of a policy stepping batched envs in 1 and 2
processes, as GAIL and DAgger collect (TorchRL's `MultiSyncCollector`) and as an evaluation
splits its rollouts (`make_env(..., workers=2)`), measured side by side in one run.

Writes outputs/bench/collection.json with the project's scaling target beside the figures
(2 processes at least `SCALING_TARGET` x the steps/s of 1 on a machine with 2 free cores).
"""
from __future__ import annotations

import argparse
import functools
import time

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from algorithms.common.collectors import process_collector

from algorithms.common.evaluation import run_evaluation
from algorithms.common.policy import ActingPolicy
from bimanual import make_env
from bimanual.config import load_env_config
from bimanual.demos import default_start_demos
from bimanual.machine import machine, write_report

SCALING_TARGET = 1.7


class _NoisyHold(torch.nn.Module):
    """A collection policy: hold still plus small Gaussian velocity noise (keeps the physics
    in the carrying phase, like an early GAIL policy)."""

    def forward(self, obs, streams=None):
        """`streams`: each rollout's own (an acting policy); None: torch's global RNG."""
        a = torch.zeros(*obs.shape[:-1], 18)
        a[..., [0, 3, 9, 12]] = 1.0
        noise = (streams.step_normal(6) if streams is not None
                 else torch.randn(*obs.shape[:-1], 6))
        a[..., [6, 7, 8, 15, 16, 17]] = 0.01 * noise
        return a


def bench_collection(sims_per_process: int = 8, horizon: int = 400,
                     processes: tuple[int, ...] = (1, 2), repeats: int = 2) -> dict:
    """Env steps/s of TorchRL's `MultiSyncCollector` with 1 and 2 processes (one batched env
    of `sims_per_process` simulations each), as GAIL collects; best of `repeats` batches."""
    cfg = load_env_config("zero_noise", ["num_start_states=2"])
    demos = default_start_demos(cfg, progress=False)
    factory = functools.partial(make_env, cfg, num_envs=sims_per_process, horizon=horizon,
                                demos=demos, progress=False)
    policy = TensorDictModule(_NoisyHold(), in_keys=["observation"], out_keys=["action"])
    out = {}
    for w in processes:
        col = process_collector([factory] * w, policy, frames_per_batch=w * sims_per_process * horizon)
        col.set_seed(0)
        it = iter(col)
        next(it)  # warm-up
        best = 0.0
        for _ in range(repeats):
            t0 = time.perf_counter()
            batch = next(it)
            best = max(best, batch.numel() / (time.perf_counter() - t0))
        col.shutdown()
        out[f"collect_{w}proc_steps_per_s"] = best
        out[f"collect_{w}proc_steps_per_s_per_process"] = best / w
    if 1 in processes and 2 in processes:
        out["collect_scaling_2_over_1"] = out["collect_2proc_steps_per_s"] / out["collect_1proc_steps_per_s"]
    return out


def bench_split_evaluation(rollouts: int = 16, horizon: int = 300,
                           workers: tuple[int, ...] = (1, 2), repeats: int = 2) -> dict:
    """Env steps/s of one evaluation (`run_evaluation`, the policy in this process) with its
    simulations stepped here (1) or split over 2 processes (`make_env(..., workers=2)`)."""
    cfg = load_env_config("zero_noise", ["num_start_states=2"])
    demos = default_start_demos(cfg, progress=False)
    hold = _NoisyHold()
    policy = ActingPolicy(lambda obs: hold(obs, policy.streams), "cpu")
    out = {}
    for w in workers:
        env = make_env(cfg, num_envs=rollouts, horizon=horizon, demos=demos, progress=False,
                       workers=w)
        best = 0.0
        for r in range(repeats + 1):  # the first one warms up
            env.reseed(np.random.SeedSequence(r))
            res = run_evaluation(env, policy, seed=r, keep_samples=False)
            if r:
                best = max(best, res["env_steps"] / res["wall_s"])
        env.close()
        out[f"eval_{w}proc_steps_per_s"] = best
    if 1 in workers and 2 in workers:
        out["eval_scaling_2_over_1"] = out["eval_2proc_steps_per_s"] / out["eval_1proc_steps_per_s"]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/collection.json")
    args = p.parse_args(argv)
    res = {**bench_collection(), **bench_split_evaluation()}
    res = {k: round(v, 4) for k, v in res.items()}
    report = {"results": res, "scaling_target": SCALING_TARGET,
              "meets_targets": {f"{k} >= {SCALING_TARGET}": res[k] >= SCALING_TARGET
                                for k in ("collect_scaling_2_over_1",)},
              "machine": machine()}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
