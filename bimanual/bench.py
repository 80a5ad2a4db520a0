"""`make bench`: speed of the environment, measured side by side in one process.

Writes outputs/bench/env.json: raw MuJoCo ms per control step (the substeps alone), the
TorchRL env's ms per control step (adapter + action decoding + controller + observation +
reward), their ratio, reset ms and controller us per call, all from the same carrying state
with the same expert actions. Targets from SPEC §8 are stored beside the figures.
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import mujoco
import numpy as np
import torch
from tensordict import TensorDict

TARGETS = {"env_ms_per_step": 0.5, "ratio_env_to_raw": 1.5, "reset_ms": 20.0,
           "controller_us_per_call": 60.0}


def machine() -> dict:
    return {"python": platform.python_version(), "cpu": platform.processor() or platform.machine(),
            "mujoco": mujoco.__version__, "torch": torch.__version__, "threads": 1}


def write_report(report: dict, path: str) -> None:
    """Write a benchmark report as JSON (and echo it)."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))


def _best_of(fn, repeats: int) -> float:
    return min(fn() for _ in range(repeats))


def bench_env(steps: int = 400, repeats: int = 5, warmup: int = 300) -> dict:
    from bimanual import make_env
    from bimanual.expert import PathInsertionExpert

    torch.set_num_threads(1)
    env = make_env("zero_noise", seed=0, progress=False, overrides=["num_start_states=2"])
    task = env.tasks[0]
    sim = task.sim
    expert = PathInsertionExpert(task)
    env.reset()
    expert.reset()
    for _ in range(warmup):  # reach the carrying phase
        task.step(expert.act())
    state = sim.get_state()
    snapshot = (task.t, task.ewma.copy(), task.phase_inserting)
    actions, ctrls = [], []
    for _ in range(steps):
        a = expert.act()
        actions.append(a)
        task.command(a)
        ctrls.append(sim.data.ctrl.copy())  # raw replays these: the same trajectory, same contacts
        sim.step()
        task.after_physics()
    actions_t = [TensorDict({"action": torch.tensor(a, dtype=torch.float32)}, []) for a in actions]

    def restore():
        sim.set_state(state)
        task.t, task.ewma, task.phase_inserting = snapshot[0], snapshot[1].copy(), snapshot[2]
        task.success = task.unstable = False

    def raw():
        restore()
        m, d = sim.model, sim.data
        n = sim.cfg.physics.n_substeps
        t0 = time.perf_counter()
        for c in ctrls:
            d.ctrl[:] = c
            mujoco.mj_step(m, d, n)
        return (time.perf_counter() - t0) / steps

    def env_step():
        restore()
        t0 = time.perf_counter()
        for td in actions_t:
            env.step(td)
        return (time.perf_counter() - t0) / steps

    def controller():
        restore()
        tp, tq = sim.flange_pos(), sim.flange_quat()
        t0 = time.perf_counter()
        for _ in range(2000):
            task.osc.compute(tp, tq)
        return (time.perf_counter() - t0) / 2000

    def reset():
        t0 = time.perf_counter()
        for _ in range(20):
            env.reset()
        return (time.perf_counter() - t0) / 20

    def expert_call():
        restore()
        t0 = time.perf_counter()
        for _ in range(500):
            expert.act()
        return (time.perf_counter() - t0) / 500

    raw_s = _best_of(raw, repeats)
    env_s = _best_of(env_step, repeats)
    out = {
        "raw_mujoco_ms_per_step": raw_s * 1e3,
        "env_ms_per_step": env_s * 1e3,
        "ratio_env_to_raw": env_s / raw_s,
        "reset_ms": _best_of(reset, repeats) * 1e3,
        "controller_us_per_call": _best_of(controller, repeats) * 1e6,
        "expert_us_per_call": _best_of(expert_call, repeats) * 1e6,
        "contacts_in_measured_state": int(sim.data.ncon),
    }
    # per-simulation cost of a batched env (evaluation and collection use these)
    benv = make_env("zero_noise", seed=0, num_envs=10, progress=False,
                    overrides=["num_start_states=2"], demos=env.demos)
    benv.reset()
    zero = TensorDict({"action": torch.zeros(10, 18)}, [10])
    zero["action"][:, 0] = zero["action"][:, 3] = zero["action"][:, 9] = zero["action"][:, 12] = 1
    t0 = time.perf_counter()
    for _ in range(100):
        benv.step(zero)
    out["batched10_ms_per_sim_step_hold_action"] = (time.perf_counter() - t0) / 1000 * 1e3
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/env.json")
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    res = bench_env(args.steps, args.repeats)
    res = {k: round(v, 4) if isinstance(v, float) else v for k, v in res.items()}
    report = {"results": res, "targets": TARGETS,
              "meets_targets": {k: res[k] <= v for k, v in TARGETS.items()},
              "machine": machine()}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
