"""`make bench` (policies): inference ms per call at batch 1 and 10, training samples/s.

Beside each inference time it puts the machine's lower bound for that call: the bench first
measures this machine's single-thread memory bandwidth (sum of a 512 MB tensor, beyond the
caches) and fp32 matmul rate (2048^2 matmul), then bound = max(weight bytes read per call /
bandwidth, FLOPs per call / matmul rate). FLOPs are counted on the timed call itself
(`torch.utils.flop_counter.FlopCounterMode`: every matmul / convolution of the call, the
Langevin chains' input-gradient products included); weight bytes are the acting network's
parameters times the network evaluations per call (Diffusion: one per denoising step, the
FiLM/step-embedding weights once per batched FiLM product; IBC: a forward and an
input-gradient pass per Langevin step plus the final energies). ratio = ms / bound (aim
<= `TARGET_RATIO`).

Every algorithm is built from its own config in `conf/train/algo/` + `conf/train/budget/paper/` (the
paper's settings) on a synthetic dataset of the real shapes, on `--device` (auto: CUDA when
available; on CPU one thread, as on the evaluation workers). Writes
outputs/bench/policies.json with the device and the project's speed targets beside the figures.
"""
from __future__ import annotations

import argparse
import os
import time

import torch
from tensordict import TensorDict
from torch.utils.flop_counter import FlopCounterMode

from algorithms.common.base import Context, build
from algorithms.config import algo_config
from bimanual.machine import machine, write_report

os.environ.setdefault("TQDM_DISABLE", "1")

TARGETS_MS_BATCH1 = {"bc": 0.2, "act": 2.0, "diffusion_ddpm100": 250.0, "diffusion_ddim10": 30.0,
                     "dagger": 0.2, "ibc": 2000.0}  # IBC: 512 samples x 100 Langevin steps
TARGET_RATIO = 1.5  # ms per call / the machine's lower bound for it (aim)


def _best(fn, repeats: int = 5) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def machine_limits(device: torch.device) -> dict:
    """This machine's memory bandwidth (GB/s: read of a 512 MB fp32 tensor, past the caches)
    and fp32 matmul rate (GFLOP/s: 2048 x 2048 x 2048), on the bench's threads."""
    n = 2048
    a = torch.randn(128 * 1024 * 1024, device=device)  # 512 MB
    t_bw = _best(lambda: (a.sum(), _sync(device)))
    x, y = torch.randn(n, n, device=device), torch.randn(n, n, device=device)
    t_mm = _best(lambda: (x @ y, _sync(device)))
    return {"mem_bandwidth_GBps": round(a.numel() * 4 / t_bw / 1e9, 2),
            "matmul_GFLOPps": round(2 * n ** 3 / t_mm / 1e9, 1)}


def _param_bytes(modules) -> int:
    return sum(p.numel() * p.element_size() for m in modules for p in m.parameters())


def weight_bytes_per_call(name: str, algo, batch: int) -> int:
    """Weight bytes one acting call must read (each network evaluation reads them once)."""
    if name == "diffusion":
        net, cfg = algo.ema_model, algo.cfg
        steps = cfg.diffusion_steps if cfg.inference == "ddpm" else cfg.inference_steps
        once = [net.step] + [b.film for b in net.film_blocks()]  # batched over a call's steps
        per_step = _param_bytes([net]) - _param_bytes(once)
        products = -(-steps // max(1, algo.film_rows // batch))
        return steps * per_step + products * _param_bytes(once)
    if name == "ibc":  # forward + input gradient per Langevin step, then the final energies
        return (2 * algo.cfg.acting_chain_steps + 1) * _param_bytes([algo.model])
    if name in ("bc", "dagger"):
        return _param_bytes([algo.net])
    if name == "act":  # the decoder only (the CVAE encoder is for training)
        m = algo.model
        return _param_bytes([m.mem_latent, m.mem_obs, m.mem_encoder, m.decoder, m.head])
    return _param_bytes([algo.model])


class SyntheticDataset:
    """Random transitions, by default with the real shapes (observation 36, action 18)."""

    def __init__(self, n_eps=20, length=200, obs_dim=36, act_dim=18):
        g = torch.Generator().manual_seed(0)
        n = n_eps * length
        self.data = TensorDict({"observation": torch.randn(n, obs_dim, generator=g),
                                "action": torch.randn(n, act_dim, generator=g),
                                "episode": torch.arange(n_eps).repeat_interleave(length)}, [n])


def _algo(name: str, device: torch.device, policy_block: int = 10, **over):
    cfg = algo_config(name, "paper", **over)
    data = SyntheticDataset()
    ctx = Context(dataset=data, obs_dim=data.data["observation"].shape[1],
                  act_dim=data.data["action"].shape[1], seed=0, device=device,
                  policy_block=policy_block)
    algo = build(cfg, ctx)
    return algo, algo.cfg


def _time(fn, min_time=1.0, min_calls=3, warmup=None) -> float:
    (warmup or fn)()
    n, t0 = 0, time.perf_counter()
    while n < min_calls or time.perf_counter() - t0 < min_time:
        fn()
        n += 1
    return (time.perf_counter() - t0) / n


def _sync(device):
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def inference(name: str, device: torch.device, batch: int, **over) -> dict:
    """ms per network call through the acting policy (one call predicts a whole chunk), the
    FLOPs (counted on the warm-up call) and weight bytes of that call. The acting block is
    the batch (`eval.policy_block`), so batch 1 is one row, not one row padded to a block."""
    algo, cfg = _algo(name, device, policy_block=batch, **over)
    obs = torch.randn(batch, 36, generator=torch.Generator().manual_seed(0))
    policy = algo.acting_policy()
    td = TensorDict({"observation": obs}, [batch])
    policy.reset(batch, 0)

    def call():
        if hasattr(algo, "executor"):
            algo.executor.queue = []  # force one network call per timed call
        policy(td)
        _sync(device)
    flops = FlopCounterMode(display=False)

    def counted():  # weights frozen: FlopCounterMode's module hooks trip on inference-mode
        params = [p for m in algo.acting_modules().values() for p in m.parameters()]  # views
        flags = [p.requires_grad for p in params]
        for p in params:
            p.requires_grad_(False)
        try:
            with flops:
                call()
        finally:
            for p, f in zip(params, flags):
                p.requires_grad_(f)
    ms = _time(call, warmup=counted) * 1e3
    return {"ms": ms, "flops": flops.get_total_flops(),
            "weight_bytes": weight_bytes_per_call(name, algo, batch)}


def draw_cost(name: str, over: dict, batch: int = 10) -> dict:
    """ms of one policy call's random draws at `batch`, side by side: each rollout from its own
    stream (what acting does) and, as before per-rollout streams, one generator over the batch
    (same numbers of draws in the same shapes per step)."""
    from bimanual.seeding import RolloutStreams, row_seeds

    g = torch.Generator().manual_seed(0)
    cfg = algo_config(name, "paper", **over)
    act = 18
    if name in ("bc", "dagger", "gail"):
        shared = lambda: torch.randn((batch, act), generator=g)  # noqa: E731
        own = lambda s: s.step_normal(act)  # noqa: E731
    elif name == "diffusion":
        steps = cfg.diffusion_steps if cfg.inference == "ddpm" else cfg.inference_steps
        draws = 1 + (steps - 1 if cfg.inference == "ddpm" else 0)  # the start, then noisy steps
        shared = lambda: [torch.randn((batch, cfg.pred_horizon, act), generator=g)  # noqa: E731
                          for _ in range(draws)]
        own = lambda s: s.normal_sequence(draws, cfg.pred_horizon, act)  # noqa: E731
    elif name == "ibc":
        k, steps = cfg.inference_samples, cfg.acting_chain_steps
        shared = lambda: (torch.rand((batch * k, act), generator=g),  # noqa: E731
                          [torch.randn((batch * k, act), generator=g) for _ in range(steps)])
        own = lambda s: (s.uniform(-1.1, 1.1, k, act), s.normal(steps, k, act))  # noqa: E731
    else:
        raise ValueError(name)
    streams = RolloutStreams(row_seeds(0, batch))
    return {"shared_stream_ms": _time(shared) * 1e3,
            "per_rollout_streams_ms": _time(lambda: own(streams)) * 1e3}


def draws_report(cases: dict, only, device: torch.device, out: str) -> None:
    res = {}
    for label, (name, over) in cases.items():
        if name == "act" or (only and label not in only):
            continue
        d = draw_cost(name, over)
        call = inference(name, device, 10, **over)["ms"]
        added = d["per_rollout_streams_ms"] - d["shared_stream_ms"]
        res[label] = {"ms_per_call_batch10": round(call, 4),
                      "draws_ms_batch10_shared_stream": round(d["shared_stream_ms"], 4),
                      "draws_ms_batch10_per_rollout_streams": round(d["per_rollout_streams_ms"], 4),
                      "draws_added_fraction_of_call_batch10": round(added / call, 4)}
        print(f"{label:18s} batch 10: call {call:10.3f} ms; draws: shared stream "
              f"{d['shared_stream_ms']:.4f} ms, per-rollout streams {d['per_rollout_streams_ms']:.4f} "
              f"ms ({100 * added / call:+.2f} % of the call)", flush=True)
    write_report({"results": res, "device": str(device), "machine": machine(),
                  "note": "one policy call's random draws at batch 10: one generator over the batch "
                          "(before per-rollout streams) against each rollout's own stream (now), "
                          "measured side by side in this run; ms_per_call_batch10 is the whole "
                          "acting call with today's draws"}, out)


def bound_ms(flops: float, weight_bytes: float, limits: dict) -> float:
    return 1e3 * max(weight_bytes / (limits["mem_bandwidth_GBps"] * 1e9),
                     flops / (limits["matmul_GFLOPps"] * 1e9))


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
    p.add_argument("--draws", action="store_true",
                   help="only the per-rollout streams' cost: each stochastic policy's draws per "
                        "call at batch 10, both ways, beside the call's own time")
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
    if args.draws:
        return draws_report(cases, only, device, args.out)
    limits = machine_limits(device)
    print("machine limits", limits, flush=True)
    res = {}
    for label, (name, over) in cases.items():
        if only and label not in only:
            continue
        r = res[label] = {}
        for b in (1, 10):
            m = inference(name, device, b, **over)
            bound = bound_ms(m["flops"], m["weight_bytes"], limits)
            r.update({f"ms_per_call_batch{b}": round(m["ms"], 4),
                      f"bound_ms_batch{b}": round(bound, 4),
                      f"ratio_batch{b}": round(m["ms"] / bound, 2),
                      f"gflop_per_call_batch{b}": round(m["flops"] / 1e9, 4),
                      f"weight_MB_per_call_batch{b}": round(m["weight_bytes"] / 1e6, 2)})
            print(f"{label:18s} batch {b:2d}: {m['ms']:10.3f} ms/call   bound {bound:10.3f} ms"
                  f"   ratio {m['ms'] / bound:5.2f}", flush=True)
        if name != "act":  # ACT acts with z = 0: it draws nothing
            d = draw_cost(name, over)
            added = d["per_rollout_streams_ms"] - d["shared_stream_ms"]
            r.update({"draws_ms_batch10_shared_stream": round(d["shared_stream_ms"], 4),
                      "draws_ms_batch10_per_rollout_streams": round(d["per_rollout_streams_ms"], 4),
                      "draws_added_fraction_of_call_batch10": round(added / r["ms_per_call_batch10"], 4)})
            print(f"{label:18s} batch 10 draws: shared stream {d['shared_stream_ms']:.4f} ms, "
                  f"per-rollout streams {d['per_rollout_streams_ms']:.4f} ms "
                  f"({100 * added / r['ms_per_call_batch10']:+.2f} % of the call)", flush=True)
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
              "machine_limits": limits,
              "target_ratio_to_bound": TARGET_RATIO,
              "meets_ratio_target": {k: {f"batch{b}": v[f"ratio_batch{b}"] <= TARGET_RATIO
                                         for b in (1, 10)}
                                     for k, v in res.items() if "ratio_batch1" in v},
              "machine": machine(),
              "note": "draws_*: one call's random draws at batch 10, one generator over the batch "
                      "(before per-rollout streams) vs each rollout's own stream (now), measured side by "
                      "side; chunked policies: one call predicts a whole chunk (executed over 4 steps); "
                      "IBC: one call is one decision (512 samples x 100 Langevin steps); bound = max(weight "
                      "bytes / bandwidth, FLOPs / matmul rate) per call, ratio = ms / bound"}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
