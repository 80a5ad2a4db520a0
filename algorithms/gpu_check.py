"""`make gpu-check`: one acceptance run of the six algorithms on a GPU, no simulator needed.

    python -m algorithms.gpu_check                    # CUDA; says so and exits 0 without one
    python -m algorithms.gpu_check --device cpu --tiny  # the same checks on the CPU, tiny nets

For each algorithm, at the paper's network sizes (`conf/train/algo` + `conf/train/budget/paper`) on
synthetic data of the real shapes (observation 36, action 18; GAIL a synthetic rollout
batch, DAgger a synthetic aggregate):
- trains `--steps` updates in fp32 and in bf16 (losses finite);
- repeats the fp32 run with the same seed on the device: `repeat_max_diff` of the acting
  weights (0 = bitwise; deterministic kernels are requested, `algorithms.common.numerics`);
- acting across devices: the device-trained weights act on the CPU within 1e-4 of the
  device (same observations, same per-rollout streams), and CPU-made weights load and act on
  the device;
- save and resume: half the updates, a checkpoint round trip (weights, optimiser, RNG state
  of every device), the other half, against the uninterrupted run;
- throughput: training samples/s and ms per decision at batch 1 and 10 beside the device's
  measured bandwidth and matmul bound (as `algorithms.bench`);
- a projection of one paper-budget run's wall time from those rates (stated assumptions).
Writes outputs/bench/gpu.json, naming the card.
"""
from __future__ import annotations

import argparse
import io
import math
import time

import torch
from tensordict import TensorDict

from algorithms.bench import (SyntheticDataset, bound_ms, inference, machine_limits,
                              training_rate)
from algorithms.common import checkpoint
from algorithms.common.base import Context, build
from algorithms.common.numerics import configure, device_record
from algorithms.config import algo_config
from bimanual.machine import machine, write_report

ALGORITHMS = ("bc", "dagger", "gail", "act", "diffusion", "ibc")
TINY = {"bc": dict(hidden=[32]), "dagger": dict(hidden=[32]),
        "gail": dict(policy_hidden=[32], vf_hidden=[32], disc_hidden=[32]),
        "act": dict(hidden=32, heads=2, ff=64), "ibc": dict(width=32, inference_samples=16,
                                                              inference_langevin_steps=5,
                                                              langevin_steps=5),
        "diffusion": dict(down_dims=[16, 32], groups=4, step_dim=16, inference_steps=4)}
# samples one paper-budget run trains on (200 demos ~ 244 000 transitions / windows)
PAPER_TRANSITIONS = 244_000


def make(name: str, device: torch.device, precision: str, tiny: bool, seed: int = 0):
    cfg = algo_config(name, "paper", **(TINY[name] if tiny else {}))
    data = SyntheticDataset(n_eps=4 if tiny else 20, length=50 if tiny else 200)
    losses = []
    ctx = Context(dataset=data, obs_dim=36, act_dim=18, seed=seed, device=device,
                  precision=precision, train_horizon=32 if tiny else 200,
                  log=lambda m, s: losses.extend(v for k, v in m.items() if "loss" in k or "nll" in k))
    torch.manual_seed(seed)
    algo = build(cfg, ctx)
    algo.losses = losses
    return algo


def gail_batch(algo, rollouts: int = 2) -> TensorDict:
    """A synthetic (rollouts, horizon) collection batch with every key GAIL's update reads."""
    h, g = algo.horizon, torch.Generator().manual_seed(algo.step)
    obs = torch.randn(rollouts, h + 1, 36, generator=g)
    step = torch.arange(h + 1).expand(rollouts, h + 1).unsqueeze(-1)
    flag = lambda: torch.zeros(rollouts, h, 1, dtype=torch.bool)  # noqa: E731
    done = flag()
    done[:, -1] = True
    return TensorDict({"observation": obs[:, :-1], "action": torch.randn(rollouts, h, 18, generator=g),
                       "step_count": step[:, :-1],
                       "next": {"observation": obs[:, 1:], "step_count": step[:, 1:],
                                "reward": torch.zeros(rollouts, h, 1), "done": done,
                                "terminated": flag(), "truncated": done.clone(),
                                "unstable": flag()}}, [rollouts, h])


def train(algo, name: str, n: int) -> None:
    """n updates of the algorithm's own kind."""
    if name in ("bc", "ibc"):
        algo.cfg.log_every = 1  # every update's loss is checked
        algo.train_until(algo.step + n)
    elif name in ("act", "diffusion"):
        algo.cfg.max_batches_per_epoch = n
        algo.train_until(algo.step + 1)
    elif name == "dagger":
        buf = algo._ensure_buffer()
        if len(buf) == 0:
            g = torch.Generator().manual_seed(0)
            m = 8 * algo.cfg.batch_size
            buf.extend(TensorDict({"observation": torch.randn(m, 36, generator=g),
                                   "expert_action": torch.randn(m, 18, generator=g)}, [m]))
        algo.cfg.max_updates_per_round = n
        algo.losses.append(algo.fit())
    elif name == "gail":
        for _ in range(n):
            metrics = algo.iteration(gail_batch(algo))
            algo.losses.append(metrics["train/disc_loss"])
            algo.step += 1


def actions(algo, obs: torch.Tensor, steps: int = 3) -> torch.Tensor:
    """The acting policy's actions for `steps` steps of fixed observations (seeded streams)."""
    policy = algo.acting_policy()
    policy.reset(len(obs), 7)
    return torch.stack([policy(TensorDict({"observation": obs.clone()}, [len(obs)]))["action"]
                        for _ in range(steps)])


def max_diff(a: dict, b: dict) -> float:
    out = 0.0
    for k, v in a.items():
        if isinstance(v, dict):
            out = max(out, max_diff(v, b[k]))
        elif torch.is_tensor(v) and v.is_floating_point():
            out = max(out, float((v.float().cpu() - b[k].float().cpu()).abs().max()) if v.numel() else 0.0)
    return out


def through_bytes(obj):
    buf = io.BytesIO()
    torch.save(obj, buf)
    buf.seek(0)
    return torch.load(buf, map_location="cpu", weights_only=True)


def check_one(name: str, device: torch.device, steps: int, tiny: bool) -> dict:
    rec: dict = {}
    for precision in ("32", "bf16"):
        algo = make(name, device, precision, tiny)
        train(algo, name, steps)
        rec[f"losses_finite_{precision}"] = bool(algo.losses) and all(map(math.isfinite, algo.losses))
        if precision == "32":
            first = algo
    again = make(name, device, "32", tiny)
    train(again, name, steps)
    rec["repeat_max_diff"] = max_diff(first.acting_state_dict(), again.acting_state_dict())
    obs = torch.randn(4, 36, generator=torch.Generator().manual_seed(1))
    on_device = actions(first, obs)
    if device.type != "cpu":
        cpu = make(name, torch.device("cpu"), "32", tiny)
        cpu.load_acting_state_dict(through_bytes(first.acting_state_dict()))
        rec["device_to_cpu_action_diff"] = float((actions(cpu, obs) - on_device.cpu()).abs().max())
        back = make(name, device, "32", tiny)
        back.load_acting_state_dict(through_bytes(cpu.acting_state_dict()))
        rec["cpu_to_device_action_diff"] = float((actions(back, obs) - actions(cpu, obs)).abs().max())
    half = make(name, device, "32", tiny)
    train(half, name, steps // 2)
    saved = through_bytes({"algo": half.state_dict(), "rng": checkpoint.rng_state()})
    resumed = make(name, device, "32", tiny)
    resumed.load_state_dict(saved["algo"])
    checkpoint.set_rng_state(saved["rng"])
    train(resumed, name, steps - steps // 2)
    whole = make(name, device, "32", tiny)  # the same updates without the round trip
    train(whole, name, steps // 2)
    train(whole, name, steps - steps // 2)
    rec["resume_max_diff"] = max_diff(resumed.acting_state_dict(), whole.acting_state_dict())
    return rec


def throughput(name: str, device: torch.device, limits: dict) -> dict:
    rec = {}
    if name in ("bc", "act", "diffusion", "ibc"):
        rec["train_samples_per_s"] = round(training_rate(name, device), 1)
    label = name if name != "gail" else None
    if label and name != "dagger":
        for b in (1, 10):
            m = inference(name, device, b)
            rec[f"ms_per_decision_batch{b}"] = round(m["ms"], 3)
            rec[f"bound_ms_batch{b}"] = round(bound_ms(m["flops"], m["weight_bytes"], limits), 4)
    return rec


def projection(name: str, rec: dict) -> dict | None:
    """Wall time of one paper-budget run at 200 demos: training samples / measured rate, plus
    10 evaluations of 10 rollouts x 2400 steps at the measured batch-10 decision time (the
    simulation's own time excluded: it runs on the CPU beside the GPU)."""
    cfg = algo_config(name, "paper")
    rate = rec.get("train_samples_per_s")
    if not rate:
        return None  # GAIL, DAgger: bound by physics collection (`make bench`)
    samples = {"bc": cfg.iterations * cfg.batch_size, "ibc": cfg.iterations * cfg.batch_size,
               "act": cfg.epochs * PAPER_TRANSITIONS, "diffusion": cfg.epochs * PAPER_TRANSITIONS}[name]
    per_decision = rec.get("ms_per_decision_batch10", 0.0) / 1e3
    executed = cfg.get("action_horizon", 1) if name in ("act", "diffusion") else 1
    evaluation = 10 * 2400 / executed * per_decision
    return {"train_samples": int(samples), "train_h": round(samples / rate / 3600, 2),
            "evaluation_h": round(evaluation / 3600, 2),
            "total_h": round((samples / rate + evaluation) / 3600, 2)}


def main(argv=None) -> dict | None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cuda")
    p.add_argument("--steps", type=int, default=20, help="updates per training check")
    p.add_argument("--tiny", action="store_true", help="small networks (a quick check of the code)")
    p.add_argument("--only", default=None, help="comma-separated algorithms")
    p.add_argument("--no-throughput", action="store_true")
    p.add_argument("--out", default="outputs/bench/gpu.json")
    a = p.parse_args(argv)
    device = torch.device(a.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        print("no CUDA device on this machine: nothing to check (gpu-check runs on a GPU node; "
              "`--device cpu --tiny` runs the same checks here)")
        return None
    numerics = configure(device, "32")
    names = a.only.split(",") if a.only else list(ALGORITHMS)
    limits = None if a.no_throughput else machine_limits(device)
    res, t0 = {}, time.perf_counter()
    for name in names:
        t = time.perf_counter()
        rec = check_one(name, device, a.steps, a.tiny)
        if limits:
            rec.update(throughput(name, device, limits))
            rec["paper_run_projection"] = projection(name, rec)
        rec["wall_s"] = round(time.perf_counter() - t, 1)
        res[name] = rec
        print(name, rec, flush=True)
    ok = {n: (r["losses_finite_32"] and r["losses_finite_bf16"] and r["resume_max_diff"] == 0.0
              and r.get("device_to_cpu_action_diff", 0.0) <= 1e-4) for n, r in res.items()}
    report = {"results": res, "passed": ok, "device": device_record(device), "numerics": numerics,
              "machine_limits": limits, "machine": machine(), "wall_s": round(time.perf_counter() - t0, 1),
              "steps": a.steps, "tiny": a.tiny,
              "note": "repeat_max_diff: same-seed rerun on the device (0 = bitwise); resume_max_diff: "
                      "checkpoint round trip at half the updates against the uninterrupted run; "
                      "*_action_diff: acting on the other device with the same weights and streams"}
    write_report(report, a.out)
    return report


if __name__ == "__main__":
    main()
