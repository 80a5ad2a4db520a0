"""How a slightly biased insertion jams, per hole geometry: the expert's insertion with a
constant sideways command added, from the same starts, in each geometry.

    python -m sweeps.insertion_margin                       # conf/insertion_margin/config.yaml
    python -m sweeps.insertion_margin demos=3 biases=[0,0.1]

A policy that brings the pins into the holes but keeps commanding a little sideways (GAIL's
mean does) seats or jams depending on how the hole's walls meet the pin. The expert's own
insertion law, plus a bias b along `axis` on both arms while it inserts, says at which b an
insertion stops seating: each geometry's `margin` is the largest bias at which every start
still seats. Per start and bias: success, the steps taken and, at the end, the worst pin's
xy offset and height above seated (mm). Writes `out` (JSON) and prints one line per bias.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from bimanual import seeding
from bimanual.config import CONF_ROOT, load_env_config
from bimanual.demos import demo_seed
from bimanual.expert import PathInsertionExpert, WaypointExpert, expert_episode
from bimanual.sim import Simulation
from bimanual.task import QuadInsert

__all__ = ["BiasedExpert", "margin_study", "main"]


class BiasedExpert(PathInsertionExpert):
    """The two-stage expert with `bias` (m/s, world frame, (3,)) added to both arms' velocity
    command while it inserts."""

    def __init__(self, task, bias: np.ndarray):
        super().__init__(task)
        self.bias = np.asarray(bias, dtype=float)

    def clean_action(self):
        dq, vel = super().clean_action()
        return (dq, vel + self.bias) if self.inserting else (dq, vel)


def one_geometry(env_cfg, seeds: list[int], biases: list[float], axis: np.ndarray,
                 progress: bool = True) -> dict:
    """Every (start, bias) episode in one geometry: per bias the successes and the ends."""
    from tqdm import tqdm

    sim = Simulation(env_cfg.scene)
    waypoint = WaypointExpert(sim, env_cfg)
    demos = [waypoint.original_demo(s) for s in seeds]
    task = QuadInsert(sim, env_cfg, np.random.default_rng(0))
    rows = []
    bar = tqdm(total=len(biases) * len(demos), desc="episodes", disable=not progress, leave=False)
    for b in biases:
        expert = BiasedExpert(task, b * axis)
        ends = []
        for i, demo in enumerate(demos):
            task.rng = task.noise.rng = np.random.default_rng(
                seeding.stream(0, seeding.Purpose.DATASET, i, 0))
            ep = expert_episode(task, expert, demo, env_cfg.task.eval_horizon)
            offset = 1000.0 * np.abs(np.asarray(task._pins) - np.asarray(task._holes))
            ends.append({"start": int(demo.seed), "success": bool(ep["success"]),
                         "steps": int(ep["length"]),
                         "xy_mm": round(float(np.linalg.norm(offset[..., :2], axis=-1).max()), 3),
                         "above_mm": round(float(offset[..., 2].max()), 3)})
            bar.update()
        rows.append({"bias": float(b), "seated": sum(e["success"] for e in ends),
                     "episodes": ends})
    bar.close()
    all_seated = [r["bias"] for r in rows if r["seated"] == len(demos)]
    margin = None
    for r in rows:  # the largest bias below which every start seats at every bias tried
        if r["seated"] < len(demos):
            break
        margin = r["bias"]
    return {"margin": margin, "all_seated_at": all_seated, "biases": rows}


def margin_study(cfg) -> dict:
    axis = np.asarray(cfg.axis, dtype=float)
    if axis.shape != (3,) or not np.linalg.norm(axis) > 0:
        raise ValueError(f"axis={list(cfg.axis)} must be a nonzero 3-vector (world frame)")
    axis = axis / np.linalg.norm(axis)
    biases = sorted(float(b) for b in cfg.biases)
    if not biases or biases[0] < 0:
        raise ValueError(f"biases={list(cfg.biases)} must be a nonempty list of values >= 0 (m/s)")
    if int(cfg.demos) < 1:
        raise ValueError(f"demos={cfg.demos} must be >= 1")
    seeds = [demo_seed(0, "train", i) for i in range(int(cfg.demos))]
    out = {"env": str(cfg.env), "scene": str(cfg.scene), "axis": axis.tolist(),
           "starts": seeds, "geometries": {}}
    for name, overrides in cfg.shapes.items():
        env_cfg = load_env_config(str(cfg.env), list(overrides), scene=str(cfg.scene))
        res = one_geometry(env_cfg, seeds, biases, axis, bool(cfg.progress))
        out["geometries"][name] = {"overrides": list(overrides), **res}
        for r in res["biases"]:
            print(f"{name:10s} bias {r['bias']:.3f} m/s: seated {r['seated']}/{len(seeds)}; "
                  f"worst end above seated {max(e['above_mm'] for e in r['episodes']):.2f} mm",
                  flush=True)
        print(f"{name:10s} margin: {res['margin']} m/s", flush=True)
    return out


def main(argv=None) -> None:
    from bimanual import cli
    from bimanual.files import write_json_atomic

    cfg = cli.compose_args(CONF_ROOT / "insertion_margin", "python -m sweeps.insertion_margin",
                           __doc__, argv)
    result = cli.run_task(margin_study, cfg)
    write_json_atomic(Path(str(cfg.out)), result)
    print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main(sys.argv[1:])
