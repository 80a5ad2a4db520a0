"""`make bench` (numerics): what pinning the CPU numerics costs, measured side by side.

The pin acts when the libraries load, so each mode runs in its own child process
(`BIMANUAL_NUMERICS=x86-64-v3`, the default, or `native`), alternated `--rounds` times on the
same machine; each figure is the best of its mode. Per mode: the batched env's ms per
simulation step (10 simulations, expert actions, as an evaluation steps them), TorchRL
collection steps/s in one process, and training samples/s of BC, ACT and Diffusion at the
paper's sizes (torch's kernels are the ones the pin holds to AVX2). Beside them, in this
process, the controller's batched algebra through `bimanual.linalg` against numpy's BLAS path
(which the simulation no longer takes, because OpenBLAS's kernels differ by CPU).

Writes outputs/bench/numerics.json.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from bimanual import cpu_numerics
from bimanual.machine import machine, write_report

MODES = (cpu_numerics.PINNED, cpu_numerics.NATIVE)


def child() -> dict:
    """One mode's figures (run in a fresh process)."""
    import torch

    from algorithms.bench import training_rate
    from algorithms.collection_bench import bench_collection
    from bimanual import make_env
    from bimanual.bench import RecordedStretch

    torch.set_num_threads(1)
    env = make_env("zero_noise", seed=0, num_envs=10, progress=False,
                   overrides=["num_start_states=2"])
    rec = RecordedStretch(env, 60, 300)
    out = {"env_batched10_ms_per_sim_step": 1e3 * min(rec.stepped() for _ in range(5))}
    out["collect_1proc_steps_per_s"] = bench_collection(
        sims_per_process=8, horizon=200, processes=(1,))["collect_1proc_steps_per_s"]
    cpu = torch.device("cpu")
    for name in ("bc", "act", "diffusion"):
        out[f"train_{name}_samples_per_s"] = training_rate(name, cpu)
    out["numerics"] = cpu_numerics.state()
    return out


def controller_algebra(batch: int = 10, nv: int = 29, calls: int = 2000) -> dict:
    """us per call of the controller's batched products, as the simulation path computes them
    (J M^-1 J^T by MuJoCo per simulation, the matrix-vector products by einsum) and through
    numpy's BLAS path."""
    import mujoco
    import numpy as np

    from bimanual import linalg

    rng = np.random.default_rng(0)
    J, X, u = rng.normal(size=(batch, 12, nv)), rng.normal(size=(batch, 12, nv)), rng.normal(size=(batch, nv))
    y, A = rng.normal(size=(batch, 12)), np.zeros((batch, 12, 12))

    def ours():
        for i in range(batch):
            mujoco.mju_mulMatMatT(A[i], J[i], X[i])
        linalg.matvec(X, u), linalg.matvec(J.transpose(0, 2, 1), y)

    def blas():
        J @ X.transpose(0, 2, 1), (X @ u[..., None])[..., 0]
        (J.transpose(0, 2, 1) @ y[..., None])[..., 0]

    def per_call(fn):
        fn()
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        return (time.perf_counter() - t0) / calls * 1e6

    pairs = [(per_call(ours), per_call(blas)) for _ in range(5)]
    a, b = min(p[0] for p in pairs), min(p[1] for p in pairs)
    return {"controller_algebra_us": a, "controller_algebra_blas_us": b,
            "controller_algebra_over_blas": a / b}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/numerics.json")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(child()))
        return
    runs: dict[str, list[dict]] = {m: [] for m in MODES}
    for r in range(args.rounds):
        for mode in MODES:
            print(f"round {r + 1}/{args.rounds}: {mode}", file=sys.stderr)
            env = dict(cpu_numerics.without_pin(os.environ), **{cpu_numerics.MODE_VARIABLE: mode})
            out = subprocess.run([sys.executable, "-m", "algorithms.numerics_bench", "--child"],
                                 env=env, capture_output=True, text=True, check=True)
            runs[mode].append(json.loads(out.stdout.strip().splitlines()[-1]))
    res = {}
    for mode in MODES:
        best = {}
        for key in runs[mode][0]:
            if key == "numerics":
                continue
            values = [run[key] for run in runs[mode]]
            best[key] = min(values) if key.endswith("_ms_per_sim_step") else max(values)
        res[mode] = best
    pinned, native = res[cpu_numerics.PINNED], res[cpu_numerics.NATIVE]
    ratios = {k: (native[k] / pinned[k] if k.endswith("_ms_per_sim_step") else pinned[k] / native[k])
              for k in pinned}
    report = {"results": {"pinned": pinned, "native": native,
                          "pinned_speed_relative_to_native": ratios,
                          **controller_algebra()},
              "numerics": {m: runs[m][0]["numerics"] for m in MODES},
              "rounds": args.rounds, "machine": machine()}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
