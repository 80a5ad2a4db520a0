"""`make bench`: speed of the environment, measured side by side in one process.

Writes outputs/bench/env.json: raw MuJoCo ms per control step (the substeps alone), the
TorchRL env's ms per control step (adapter + action decoding + controller + observation +
reward), their ratio, reset ms and controller us per call, all from the same carrying state
with the same expert actions. The project's speed targets (`TARGETS`, `AIMS`) are stored
beside the figures.
"""
from __future__ import annotations

import argparse
import time

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
import mujoco
import numpy as np
import torch
from tensordict import TensorDict

from bimanual.config import load_env_config
from bimanual.machine import machine, write_report

# the project's speed targets: ratios to the physics measured beside them (absolute times vary
# run to run)
TARGETS = {"ratio_env_to_raw": 2.5, "batched10_ratio_env_to_raw": 1.5,
           "batched32_ratio_env_to_raw": 1.5, "reset_ms": 20.0}
AIMS = {"batched10_ratio_env_to_raw": 1.2, "batched32_ratio_env_to_raw": 1.2}


def _best_of(fn, repeats: int) -> float:
    return min(fn() for _ in range(repeats))


def _side_by_side(a, b, repeats: int) -> tuple[float, float]:
    """Best of `repeats` for two measurements taken alternately, so that both see the same
    moments of a shared machine (their ratio is the figure that counts)."""
    pairs = [(a(), b()) for _ in range(repeats)]
    return min(p[0] for p in pairs), min(p[1] for p in pairs)


class RecordedStretch:
    """An env brought to the carrying phase by the expert, plus a recorded stretch of expert
    actions and the controls they produced: env and raw MuJoCo replay the same trajectory."""

    def __init__(self, env, steps: int, warmup: int):
        from bimanual.expert import PathInsertionExpert

        self.env, self.steps = env, steps
        self.tasks = env.tasks
        self.experts = [PathInsertionExpert(t) for t in self.tasks]
        env.reset()
        for t, e in zip(self.tasks, self.experts):
            e.reset()
            for _ in range(warmup):
                t.step(e.act())
        self.snap = [(t.sim.get_state(), t.t, t.ewma.copy(), e.inserting)
                     for t, e in zip(self.tasks, self.experts)]
        acts, self.ctrls = [], []
        for _ in range(steps):
            row, crow = [], []
            for t, e in zip(self.tasks, self.experts):
                a = e.act()
                t.command(a)
                crow.append(t.sim.data.ctrl.copy())
                t.sim.step()
                t.after_physics()
                row.append(a)
            acts.append(np.stack(row))
            self.ctrls.append(crow)
        shape = env.action_spec.shape
        self.actions = [TensorDict({"action": torch.tensor(a, dtype=torch.float32).reshape(shape)},
                                   env.batch_size) for a in acts]

    def restore(self):
        for t, e, (state, step, ewma, phase) in zip(self.tasks, self.experts, self.snap):
            t.sim.set_state(state)
            t.t, t.ewma, e.inserting = step, ewma.copy(), phase
            t.success = t.unstable = False
            t._refresh()
        self.env._flags[:] = False

    def raw(self) -> float:
        """Seconds per control step per simulation: the substeps alone."""
        self.restore()
        sims = [t.sim for t in self.tasks]
        n = sims[0].cfg.physics.n_substeps
        t0 = time.perf_counter()
        for crow in self.ctrls:
            for sim, c in zip(sims, crow):
                sim.data.ctrl[:] = c
                mujoco.mj_step(sim.model, sim.data, n)
        return (time.perf_counter() - t0) / (self.steps * len(sims))

    def stepped(self) -> float:
        """Seconds per control step per simulation through `env.step`. Each step gets an
        action TensorDict without a "next" entry, as in a rollout (env.step writes "next"
        into its input, and a preset "next" would take TorchRL's merge path)."""
        self.restore()
        t0 = time.perf_counter()
        for td in self.actions:
            self.env.step(td).pop("next")
        return (time.perf_counter() - t0) / (self.steps * len(self.tasks))


def bench_env(steps: int = 400, repeats: int = 5, warmup: int = 300) -> dict:
    from bimanual import make_env

    torch.set_num_threads(1)
    env = make_env("zero_noise", seed=0, progress=False, overrides=["num_start_states=2"])
    rec = RecordedStretch(env, steps, warmup)
    task, sim, expert = rec.tasks[0], rec.tasks[0].sim, rec.experts[0]

    def controller():
        rec.restore()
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
        rec.restore()
        t0 = time.perf_counter()
        for _ in range(500):
            expert.act()
        return (time.perf_counter() - t0) / 500

    raw_s, env_s = _side_by_side(rec.raw, rec.stepped, repeats)
    out = {
        "raw_mujoco_ms_per_step": raw_s * 1e3,
        "env_ms_per_step": env_s * 1e3,
        "ratio_env_to_raw": env_s / raw_s,
        "reset_ms": _best_of(reset, repeats) * 1e3,
        "controller_us_per_call": _best_of(controller, repeats) * 1e6,
        "expert_us_per_call": _best_of(expert_call, repeats) * 1e6,
        "contacts_in_measured_state": int(sim.data.ncon),
    }
    # batched envs, as evaluation and collection use them: per-simulation cost
    for n in (10, 32):
        benv = make_env("zero_noise", seed=0, num_envs=n, progress=False, demos=env.demos)
        brec = RecordedStretch(benv, max(50, steps * 4 // n), warmup)
        braw, benv_s = _side_by_side(brec.raw, brec.stepped, repeats)
        out.update({f"batched{n}_raw_ms_per_sim_step": braw * 1e3,
                    f"batched{n}_env_ms_per_sim_step": benv_s * 1e3,
                    f"batched{n}_ratio_env_to_raw": benv_s / braw})
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/env.json")
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args(argv)
    res = bench_env(args.steps, args.repeats)
    res = {k: round(v, 4) if isinstance(v, float) else v for k, v in res.items()}
    report = {"results": res, "targets": TARGETS, "aims": AIMS,
              "meets_targets": {k: res[k] <= v for k, v in TARGETS.items() if k in res},
              "machine": machine()}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
