"""`make bench` (GAIL's iteration): what one iteration at the paper's settings (16 rollouts x
1600 steps over `workers` collector processes) costs against the physics it simulates.

- The collection: GAIL's policy and collector at the paper's batch, with the step count made
  by the env (as GAIL collects) and by TorchRL's `StepCounter` transform (as it collected
  before), taking turns; beside them the raw MuJoCo substeps of the same number of control
  steps split over the same processes (an expert stretch of the carrying phase replayed).
- The update (learned reward, GAE, TRPO step, value fit, discriminator step) on a synthetic
  batch of that size, with the value fit's Fisher-vector products on the whole batch and on
  the default share, taking turns.

The update runs in the main process while the collector processes wait, so the iteration is
their sum; the paper budget's wall follows from it (without evaluations). Writes
outputs/bench/gail.json.
"""
from __future__ import annotations

import argparse
import functools
import time

import torch
from tensordict import TensorDict

from algorithms.bench import _algo
from algorithms.common.collectors import process_collector
from algorithms.config import algo_config
from algorithms.gail import _counted_env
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


def _transform_counted(factory):
    """The training env as GAIL built it before the env counted its own steps."""
    from torchrl.envs import StepCounter, TransformedEnv

    return TransformedEnv(factory(), StepCounter())


def collection_seconds(rollouts: int, steps: int, workers: int, repeats: int) -> dict:
    """Best-of-`repeats` seconds per collected batch for each way of counting steps (the two
    collectors taking turns), and the raw physics of as many control steps over `workers`."""
    from bimanual import make_env
    from bimanual.bench import RecordedStretch
    from bimanual.config import load_env_config
    from bimanual.demos import default_start_demos

    cfg = load_env_config("zero_noise", ["num_start_states=2"])
    demos = default_start_demos(cfg, progress=False)
    factory = functools.partial(make_env, cfg, num_envs=rollouts // workers, horizon=steps,
                                demos=demos, progress=False)
    actor = _algo("gail", torch.device("cpu"))[0]._cpu_actor()
    collectors = {label: process_collector([functools.partial(wrap, factory)] * workers, actor,
                                           frames_per_batch=rollouts * steps)
                  for label, wrap in (("collect_step_count_in_env", _counted_env),
                                      ("collect_step_count_transform", _transform_counted))}
    iterators = {}
    for label, col in collectors.items():
        col.set_seed(0)
        iterators[label] = iter(col)
        next(iterators[label])  # warm-up: worker start, first-call allocations
    best = {label: float("inf") for label in collectors}
    for r in range(repeats):
        for label, col in collectors.items():
            col.set_seed(1 + r)  # the same episodes for both
            t0 = time.perf_counter()
            next(iterators[label])
            best[label] = min(best[label], time.perf_counter() - t0)
    for col in collectors.values():
        col.shutdown()
    stretch = RecordedStretch(make_env(cfg, seed=0, demos=demos, progress=False), 400, 300)
    raw = min(stretch.raw() for _ in range(repeats))
    best["physics"] = rollouts * steps * raw / workers
    return best


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/gail.json")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--steps", type=int, default=1600, help="steps per rollout (the training "
                   "horizon; fewer for a quick look: the per-iteration figures shrink with it)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    cfg = algo_config("gail", "paper")
    rollouts, steps, workers = cfg.rollouts_per_iteration, args.steps, cfg.workers
    collect = collection_seconds(rollouts, steps, workers, max(2, args.repeats - 1))
    for label, s in collect.items():
        print(f"{label:28s} {s:6.2f} s per iteration ({rollouts} x {steps} steps, "
              f"{workers} processes)", flush=True)
    variants = {"vf_fisher_whole_batch": {"vf_fvp_fraction": 1.0},
                f"vf_fisher_share_{cfg.vf_fvp_fraction:g}": {}}
    seconds = update_seconds(variants, rollouts, steps, args.repeats)
    for label, s in seconds.items():
        print(f"{label:28s} update {s:6.2f} s per iteration ({rollouts} x {steps} steps)",
              flush=True)
    share = f"vf_fisher_share_{cfg.vf_fvp_fraction:g}"
    now = collect["collect_step_count_in_env"]
    iteration = {"collect_s": now, "update_s": seconds[share]}
    res = {"collect_s": {k: round(v, 3) for k, v in collect.items()},
           "collect_over_physics": round(now / collect["physics"], 2),
           "step_count_speedup": round(collect["collect_step_count_transform"] / now, 3),
           "update_s": {k: round(v, 3) for k, v in seconds.items()},
           "vf_fisher_speedup": round(seconds["vf_fisher_whole_batch"] / seconds[share], 2),
           "iteration_s": round(sum(iteration.values()), 3),
           "iteration_over_physics": round(sum(iteration.values()) / collect["physics"], 2),
           "paper_budget_h": round(cfg.iterations * sum(iteration.values()) / 3600, 1),
           "paper_budget_h_physics_alone": round(cfg.iterations * collect["physics"] / 3600, 1)}
    print(f"iteration {res['iteration_s']:.2f} s = {res['iteration_over_physics']:.1f} x its "
          f"physics; the paper's {cfg.iterations} iterations: {res['paper_budget_h']} h "
          f"(physics alone: {res['paper_budget_h_physics_alone']} h)", flush=True)
    write_report({"results": res, "machine": machine(), "threads": 1,
                  "settings": {"rollouts": rollouts, "steps": steps, "workers": workers},
                  "note": "GAIL's collection (its policy, collector and env, the two ways of "
                          "counting steps taking turns) and one update on a synthetic batch of "
                          "the paper's size (variants taking turns), best of repeats; physics: "
                          "raw MuJoCo substeps of as many control steps split over the "
                          "processes; paper_budget_h: iterations x (collection + update), "
                          "without evaluations"},
                 args.out)


if __name__ == "__main__":
    main()
