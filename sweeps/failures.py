"""Where a policy's rollouts fail: phase, distance from the pins, and what it saw that its
demos never showed it.

    python -m sweeps.failures outputs/runs/bc/zero_noise/paper/demos200_seed0 [--out f.json]
    python -m sweeps.failures <run dir> --eval 3     # evaluation 3 (eval.save_all_rollouts=true)
    python -m sweeps.failures <run dir> --tail 1     # the demos' range: their 1-99 % values

Reads a run's best evaluation (`best_rollouts.npz`: every step's observation and action;
each rollout's success from `policy/config.json`, or from `results.json` in a record that ships
without the policy), or with `--eval k` any evaluation of a run trained with
`eval.save_all_rollouts=true` (`rollouts/eval<k>.npz`), and the expert dataset it trained on.
Per rollout, from its observations (per arm: [6-D rotation to the goal, goal - flange (m),
cbrt(pin - hole) (m^(1/3)), EWMA force (N), EWMA torque (N m)]; the pin-hole offset here is
the observed one, without noise at zero noise):

- `end_offset_mm`: |pin - hole| of each arm's pair at the last step, as (xy, z) in mm;
- `closest_xy_mm`: the smallest xy offset the rollout reached (did it ever line up?);
- `phase`: where it ended: `seated` (success), `aligned` (xy inside the success test's band,
  `task.success.tol_xy` of the run's config, 2 mm by default, but not down: jammed or still
  pressing), `near` (xy inside `task.success.hover_pos_tol`, 20 mm, where the expert
  switches to insertion: not lined up), `far` (never came near the pins: path following
  failed);
- `outside_demos`: the fraction of its steps with some feature outside the expert data's
  range (its 0.1-99.9 % values; `--tail`), and the feature group most often outside (e.g.
  force);
- `action_change`: the mean |v_t - v_(t-1)| (m/s) of its commanded velocities between
  consecutive control steps, beside the demos' (`demos_action_change`): a policy whose
  action jumps from step to step (a search that lands in a different place each time) fails
  even when its average action error is small.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ARM = 18
GROUPS = {"rotation": slice(0, 6), "goal": slice(6, 9), "pin_hole": slice(9, 12),
          "force": slice(12, 15), "torque": slice(15, 18)}


@dataclass(frozen=True)
class Bands:
    """The xy offsets (mm) that name where a rollout ended: inside `aligned_mm` it is lined up
    for the success test, inside `near_mm` the expert would be inserting."""

    aligned_mm: float
    near_mm: float

    @classmethod
    def of_run(cls, cfg) -> "Bands":
        s = cfg.env.task.success
        return cls(aligned_mm=1000.0 * float(s.tol_xy), near_mm=1000.0 * float(s.hover_pos_tol))


def offsets_mm(obs: np.ndarray) -> np.ndarray:
    """(T, 2 arms, 3) pin - hole offsets in mm from observations (T, 36)."""
    feat = obs.reshape(len(obs), 2, ARM)[:, :, GROUPS["pin_hole"]]
    return 1000.0 * feat ** 3


def phase(success: bool, end_xy_mm: float, bands: Bands) -> str:
    if success:
        return "seated"
    if end_xy_mm < bands.aligned_mm:
        return "aligned"
    return "near" if end_xy_mm < bands.near_mm else "far"


def action_change(actions: np.ndarray, episode: np.ndarray) -> float:
    """`bimanual.benchmark.action_change`, rounded for the report."""
    from bimanual.benchmark import action_change as mean_change

    return round(mean_change(actions, episode), 4)


def analyse(obs: np.ndarray, actions: np.ndarray, rollout: np.ndarray, successes: list[bool],
            expert: dict[str, np.ndarray], bands: Bands, tail_pct: float = 0.1) -> dict:
    """Per-rollout failure records and a summary (see the module docstring); `expert` holds the
    expert data's `observation`, `action` and `episode`, whose range leaves out `tail_pct` %
    of its values on each side."""
    if not 0.0 <= tail_pct < 50.0:
        raise ValueError(f"tail_pct={tail_pct} must be in [0, 50) (percent left out on each side)")
    lo, hi = np.percentile(expert["observation"], [tail_pct, 100.0 - tail_pct], axis=0)
    per = []
    for i, ok in enumerate(successes):
        mine = rollout == i
        o = obs[mine]
        if not len(o):
            continue
        off = offsets_mm(o)
        xy = np.linalg.norm(off[..., :2], axis=-1)  # (T, arms)
        end_xy = float(xy[-1].max())  # the worse arm decides
        outside = (o < lo) | (o > hi)
        by_group = {g: float(outside.reshape(len(o), 2, ARM)[:, :, s].any(axis=(1, 2)).mean())
                    for g, s in GROUPS.items()}
        per.append({"rollout": i, "success": bool(ok), "steps": len(o),
                    "phase": phase(bool(ok), end_xy, bands),
                    "end_offset_mm": [[round(float(x), 2), round(float(abs(off[-1, a, 2])), 2)]
                                      for a, x in enumerate(xy[-1])],
                    "closest_xy_mm": round(float(xy.max(axis=1).min()), 2),
                    "outside_demos": round(float(outside.any(axis=1).mean()), 3),
                    "most_outside": max(by_group, key=by_group.get) if outside.any() else None,
                    "action_change": action_change(actions[mine], rollout[mine])})
    phases = [r["phase"] for r in per]

    def mean_outside(success: bool) -> float | None:  # None: no such rollout
        vals = [r["outside_demos"] for r in per if r["success"] == success]
        return round(float(np.mean(vals)), 3) if vals else None

    return {"bands_mm": dataclasses.asdict(bands), "tail_pct": tail_pct, "rollouts": per,
            "phases": {p: phases.count(p) for p in ("seated", "aligned", "near", "far")},
            "failed_outside_demos": mean_outside(False), "seated_outside_demos": mean_outside(True),
            "demos_action_change": action_change(expert["action"], expert["episode"])}


def analyse_run(run_dir: Path, evaluation: int | None = None, tail_pct: float = 0.1) -> dict:
    """A run's best evaluation so far (`policy/` and `best_rollouts.npz`: a run still training
    can be read too), or its evaluation `evaluation` (`rollouts/eval<k>.npz`), against the
    expert data of its `config.yaml`."""
    from omegaconf import OmegaConf

    from algorithms.common import policy_file
    from bimanual.dataset import dataset_dir, load_dataset

    cfg = OmegaConf.load(run_dir / "config.yaml")
    if evaluation is None:
        best = (policy_file.read_config(run_dir / policy_file.FOLDER)["evaluation"]
                if policy_file.is_policy_folder(run_dir / policy_file.FOLDER)
                else json.loads((run_dir / "results.json").read_text())["best"])
        samples = np.load(run_dir / "best_rollouts.npz")
        successes, step = best["successes"], best["step"]
    else:
        samples = np.load(run_dir / "rollouts" / f"eval{evaluation}.npz")
        successes, step = samples["successes"].tolist(), int(samples["step"])
    expert = load_dataset(dataset_dir(cfg.data.root, cfg.env.name, "train", cfg.env.scene.variant),
                          n_episodes=int(cfg.demos), verify=False)
    out = analyse(samples["observation"], samples["action"], samples["rollout"], successes,
                  {k: expert.data[k].numpy() for k in ("observation", "action", "episode")},
                  Bands.of_run(cfg), tail_pct)
    return {"run": str(run_dir), "evaluation": "best" if evaluation is None else evaluation,
            "best_step" if evaluation is None else "step": step, **out}


def main(argv=None) -> None:
    from bimanual import cli  # lazy: importing bimanual loads torch

    p = cli.ArgParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path, help="a finished run directory of train.py")
    p.add_argument("--out", type=Path, default=None, help="also write the record as JSON here")
    p.add_argument("--eval", type=int, default=None, dest="evaluation",
                   help="this evaluation (0-based) instead of the best; needs a run trained "
                        "with eval.save_all_rollouts=true")
    p.add_argument("--tail", type=float, default=0.1, metavar="PCT",
                   help="percent of the expert data's values left out on each side of the range "
                        "that `outside_demos` tests against (default 0.1: its 0.1-99.9 %% values)")
    args = p.parse_args(argv)
    if not 0.0 <= args.tail < 50.0:
        p.error(f"--tail {args.tail} must be in [0, 50): the percent of the demos' values left "
                f"out on each side of their range")
    if args.evaluation is None:
        needs = ("config.yaml", "best_rollouts.npz")
        how = "that has evaluated once, with eval.save_best_rollouts=true"
        if not any((args.run / f).exists() for f in ("policy", "results.json")):
            needs += ("policy",)  # neither: name the one a run has while it trains
    else:
        needs = ("config.yaml", f"rollouts/eval{args.evaluation}.npz")
        how = (f"trained with eval.save_all_rollouts=true that has run evaluation "
               f"{args.evaluation} (0-based)")
    for need in needs:
        if not (args.run / need).exists():
            print(f"error: {args.run / need} does not exist: give a run directory of train.py "
                  f"{how}", file=sys.stderr)
            sys.exit(2)
    try:
        rec = analyse_run(args.run, args.evaluation, args.tail)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:  # damaged files
        cli.fail(f"{args.run}: a file of the run does not read "
                 f"({' '.join(str(err).split())[:200]}); give a run whose files are whole")
    which = (f"best evaluation at step {rec['best_step']}" if args.evaluation is None
             else f"evaluation {args.evaluation} at step {rec['step']}")
    print(f"{rec['run']} ({which}): phases {rec['phases']}; "
          f"steps outside the demos' range: failed {rec['failed_outside_demos']}, "
          f"seated {rec['seated_outside_demos']}; the demos' action change "
          f"{rec['demos_action_change']} m/s per step")
    for r in rec["rollouts"]:
        print(f"  rollout {r['rollout']}: {r['phase']:8s} {r['steps']:5d} steps, end |xy|, |z| per arm "
              f"{r['end_offset_mm']} mm, closest xy {r['closest_xy_mm']} mm, outside demos "
              f"{r['outside_demos']:.1%} (most: {r['most_outside']}), action change "
              f"{r['action_change']} m/s per step")
    if args.out:
        args.out.write_text(json.dumps(rec, indent=1))


if __name__ == "__main__":
    main()
