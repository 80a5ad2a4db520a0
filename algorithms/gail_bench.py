"""`make bench` (GAIL's update): seconds of one GAIL iteration's update (learned reward, GAE,
TRPO step, value fit, discriminator step) on a batch of the paper's size (16 rollouts x 1600
steps), with the value fit's Fisher-vector products on the whole batch and on the default
share, measured side by side in one run, and the paper budget's wall they imply beside the
collection rate of `algorithms.collection_bench` when its report is there.

The update runs in the main process while the collector processes wait, so its seconds add
to every iteration's collection. Writes outputs/bench/gail.json.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from algorithms.bench import _algo
from algorithms.config import algo_config
from bimanual.machine import machine, write_report


def paper_batch(rollouts: int, steps: int, seed: int = 1) -> TensorDict:
    """A collected batch of the shapes and keys GAIL trains on: random states and actions,
    every row truncated at the training horizon (no early ends: the most work per row)."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(steps).expand(rollouts, steps).unsqueeze(-1)
    flag = lambda: torch.zeros(rollouts, steps, 1, dtype=torch.bool)  # noqa: E731
    truncated = t + 1 == steps
    nxt = TensorDict({"observation": torch.randn(rollouts, steps, 36, generator=g),
                      "step_count": t + 1, "reward": torch.randn(rollouts, steps, 1, generator=g),
                      "done": truncated.clone(), "terminated": flag(), "truncated": truncated,
                      "unstable": flag(), "success": flag()}, [rollouts, steps])
    return TensorDict({"observation": torch.randn(rollouts, steps, 36, generator=g),
                       "action": torch.randn(rollouts, steps, 18, generator=g),
                       "step_count": t, "next": nxt}, [rollouts, steps])


def update_seconds(variants: dict, rollouts: int, steps: int, repeats: int) -> dict:
    """Best-of-`repeats` seconds per update for each variant (algorithm overrides), the
    variants taking turns so that a change of the machine's load falls on all of them."""
    algos = {label: _algo("gail", torch.device("cpu"), **over)[0] for label, over in variants.items()}
    best = {label: float("inf") for label in variants}
    for algo in algos.values():  # warm-up: first-call allocations
        algo.iteration(paper_batch(rollouts, steps))
    for r in range(repeats):
        for label, algo in algos.items():
            batch = paper_batch(rollouts, steps, seed=2 + r)
            t0 = time.perf_counter()
            algo.iteration(batch)
            best[label] = min(best[label], time.perf_counter() - t0)
    return best


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/gail.json")
    p.add_argument("--collection", default="outputs/bench/collection.json",
                   help="collection_bench's report, for the per-iteration projection")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    cfg = algo_config("gail", "paper")
    rollouts, steps = cfg.rollouts_per_iteration, 1600
    variants = {"vf_fisher_whole_batch": {"vf_fvp_fraction": 1.0},
                f"vf_fisher_share_{cfg.vf_fvp_fraction:g}": {}}
    seconds = update_seconds(variants, rollouts, steps, args.repeats)
    for label, s in seconds.items():
        print(f"{label:28s} update {s:6.2f} s per iteration ({rollouts} x {steps} steps)",
              flush=True)
    res = {"update_s": {k: round(v, 3) for k, v in seconds.items()},
           "speedup": round(seconds["vf_fisher_whole_batch"]
                            / seconds[f"vf_fisher_share_{cfg.vf_fvp_fraction:g}"], 2)}
    collection = Path(args.collection)
    if collection.exists():
        rates = json.loads(collection.read_text()).get("results", {})
        rate = rates.get("collect_2proc_steps_per_s")
        if rate:
            collect_s = rollouts * steps / rate
            res["collect_s_at_bench_rate"] = round(collect_s, 3)
            res["paper_budget_h"] = {k: round(cfg.iterations * (collect_s + v) / 3600, 1)
                                     for k, v in seconds.items()}
    write_report({"results": res, "machine": machine(), "threads": 1,
                  "note": "one GAIL update on a synthetic batch of the paper's size, variants "
                          "alternated in one run (best of repeats); paper_budget_h adds the "
                          "collection at collection_bench's 2-process rate, without evaluations"},
                 args.out)


if __name__ == "__main__":
    main()
