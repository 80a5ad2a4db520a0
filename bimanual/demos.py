"""Generating demonstrations: original demos, expert datasets, and the CLI that builds them.

The pipeline, one floor above the task and the experts:
1. an original demo per seed (`generate_demos`): the waypoint expert's pick-up and transfer,
   recorded as a `bimanual.course.OriginalDemo` (course, start pose, post-grasp state);
2. an expert episode per original demo (`build_dataset`): the two-stage expert from the demo's
   post-grasp state under one noise level, its noise stream from `episode_seed`;
3. the successful episodes stored as one dataset folder (`bimanual.dataset`), the split's original
   demos merged beside it (the start states for environments and DAgger).

Train and validation never share a demo seed (`demo_seed`). Generation is resumable (finished parts
stay on disk) and safe under concurrent jobs (a generation lock per dataset folder). The record
type and its `.npz` I/O live in `bimanual.course`; `OriginalDemo`, `load_demos` and `save_demos`
are re-exported here for callers of the pipeline.

    python -m bimanual.demos env=high_noise n=200 [n_val=50 workers=2 seed=0 import_path=...]
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import multiprocessing as mp
import os
import shutil
import time
import zlib
from pathlib import Path

import numpy as np

from bimanual import cpu_numerics, seeding
from bimanual.config import (CONF_ROOT, REPO_DIR, SETTINGS_ADDED_SINCE_DATASETS, attempt_limit,
                             load_env_config)
from bimanual.course import OriginalDemo, load_demos, save_demos  # also re-exported
from bimanual.dataset import DatasetError, code_version, dataset_dir, generation_lock, write_dataset
from bimanual.expert import PathInsertionExpert, PickupFailed, WaypointExpert, expert_episode
from bimanual.files import atomic_write, sweep_temporaries
from bimanual.sim import Simulation
from bimanual.stats import json_number, mean_se
from bimanual.task import QuadInsert

__all__ = ["OriginalDemo", "load_demos", "save_demos", "config_fingerprint", "generate_demos",
           "default_start_demos", "demo_seed", "episode_seed", "ensure_dataset", "build_dataset",
           "main"]


def as_recorded(cfg) -> dict:
    """An env config as datasets record it: settings added since datasets were first made are
    left out where they hold the value every earlier dataset had, so the same data gets the
    same fingerprint and metadata (and identity) as before they existed."""
    out = dataclasses.asdict(cfg)
    for group, key, before in SETTINGS_ADDED_SINCE_DATASETS:
        if out["scene"][group].get(key) == before:
            del out["scene"][group][key]
    return out


def config_fingerprint(cfg, with_noise: bool = False) -> str:
    """Hash of everything that shapes a demo (scene, controller, task, grip) and, for expert
    datasets, also the expert and the noise: a cache key, and the identity that datasets are
    checked against."""
    recorded = as_recorded(cfg)
    payload = {k: recorded[k] for k in ("scene", "controller", "task")}
    payload["grip"] = [cfg.noise.strong_grip, cfg.noise.strong_grip_factor]
    if with_noise:
        payload["expert"] = recorded["expert"]
        payload["noise"] = recorded["noise"]
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def generate_demos(cfg, seeds, progress: bool = True) -> list[OriginalDemo]:
    """Run the scripted pick-up and transfer once per seed (one simulation, sequential)."""
    from tqdm import tqdm

    expert = WaypointExpert(Simulation(cfg.scene), cfg)
    return [expert.original_demo(int(s))
            for s in tqdm(list(seeds), desc="original demos", disable=not progress, leave=False)]


def default_start_demos(cfg, progress: bool = True, lock_timeout_s: float = 3600.0
                        ) -> list[OriginalDemo]:
    """A small cached pool of original demos, for environments made without a demo set.
    Concurrent first uses build it once (under a lock); the others wait and load it."""
    root = Path(cfg.cache_dir)
    if not root.is_absolute():
        root = REPO_DIR / root
    path = root / f"starts_{config_fingerprint(cfg)}_{cfg.num_start_states}.npz"
    with generation_lock(path, lock_timeout_s):
        if path.exists():
            try:
                return load_demos(path)
            except ValueError:
                pass  # a damaged cache is rebuilt below
        demos = generate_demos(cfg, range(10_000, 10_000 + cfg.num_start_states), progress)
        save_demos(demos, path)
    return demos


# ------------------------------------------------------------------------ expert datasets
SPLIT_SEED_OFFSET = {"train": 0, "val": 500_000}


def demo_seed(base_seed: int, split: str, index: int) -> int:
    """One seed per original demo; train and validation never share one."""
    return base_seed * 1_000_000 + SPLIT_SEED_OFFSET[split] + index


def episode_seed(base_seed: int, split: str, index: int, env_name: str) -> np.random.SeedSequence:
    """The noise stream of expert episode `index` of a split at one noise level."""
    return seeding.stream(base_seed, seeding.Purpose.DATASET, SPLIT_SEED_OFFSET[split] + index,
                          zlib.crc32(env_name.encode()))


_WORKER: dict = {}


def _worker_init(cfg) -> None:
    """Per process: one simulation, the waypoint expert, the task and the two-stage expert."""
    import torch

    torch.set_num_threads(1)
    sim = Simulation(cfg.scene)
    task = QuadInsert(sim, cfg, np.random.default_rng(0))
    _WORKER.update(cfg=cfg, sim=sim, waypoint=WaypointExpert(sim, cfg), task=task,
                   expert=PathInsertionExpert(task),
                   numerics_problems=cpu_numerics.state()["problems"])


def _work(job: dict) -> dict:
    """One episode: its original demo (cached, imported or generated), then the expert."""
    cfg, task = _WORKER["cfg"], _WORKER["task"]
    demo_path = Path(job["demo_path"])
    try:
        if demo_path.exists():
            demo = load_demos(demo_path)[0]
        elif job.get("imported") is not None:
            demo = _WORKER["waypoint"].complete(job["imported"])
            save_demos([demo], demo_path)
        else:
            demo = _WORKER["waypoint"].original_demo(job["demo_seed"])
            save_demos([demo], demo_path)
    except PickupFailed as err:
        return dict(index=job["index"], success=False, failed_pickup=str(err), length=0,
                    numerics_problems=_WORKER["numerics_problems"], **{"return": float("nan")})
    rng = np.random.default_rng(job["episode_seed"])
    task.rng = task.noise.rng = rng
    ep = expert_episode(task, _WORKER["expert"], demo, cfg.task.eval_horizon)
    with atomic_write(job["episode_path"]) as tmp:
        np.savez(tmp, **{k: v for k, v in ep.items() if isinstance(v, np.ndarray)})
    return dict(index=job["index"], success=ep["success"], unstable=ep["unstable"],
                length=ep["length"], numerics_problems=_WORKER["numerics_problems"],
                **{"return": ep["return"]})


def _numerics_record(results: list[dict]) -> dict:
    """This process's CPU numerics, not pinned if any worker's pin failed (named once each)."""
    extra = [f"a worker: {p}" for r in results for p in r.get("numerics_problems", [])]
    return cpu_numerics.with_problems(cpu_numerics.state(), extra)


def ensure_dataset(cfg, split: str, n: int, root="data/datasets", originals="data/original",
                   seed: int = 0, workers: int = 2, lock_timeout_s: float = 3600.0,
                   progress: bool = True, max_attempts: int | None = None) -> bool:
    """Make sure the dataset of (level, split) exists; generate `n` episodes if it does not.

    Safe under concurrent jobs: the first takes the generation lock and builds, the others
    wait on it and then find the finished folder. Returns True when this call generated."""
    out = dataset_dir(root, cfg.name, split, cfg.scene.variant)
    if (out / "meta.json").exists():
        return False
    with generation_lock(out, lock_timeout_s):
        if (out / "meta.json").exists():
            return False  # another job finished it while we waited
        _build_dataset(cfg, split, n, root, originals, seed, workers, None, progress, max_attempts)
    return True


def build_dataset(cfg, split: str, n: int, root="data/datasets", originals="data/original",
                  seed: int = 0, workers: int = 2, imported: list[OriginalDemo] | None = None,
                  progress: bool = True, lock_timeout_s: float = 3600.0,
                  max_attempts: int | None = None) -> dict:
    """Generate `n` successful expert episodes for one env and split; resumable.

    Finished episodes and original demos are kept as parts on disk, so a killed run started
    again continues where it stopped. Failed episodes are replaced by the next seeds (the set
    stays a pure function of `seed`), up to `max_attempts` episodes in all (None: 10 n + 100,
    enough for an expert that succeeds one time in ten). Returns the summary (also saved
    beside the dataset).
    Holds the generation lock of the dataset folder while it works."""
    with generation_lock(dataset_dir(root, cfg.name, split, cfg.scene.variant), lock_timeout_s):
        return _build_dataset(cfg, split, n, root, originals, seed, workers, imported, progress,
                              max_attempts)


def _build_dataset(cfg, split, n, root, originals, seed, workers, imported, progress,
                   max_attempts) -> dict:
    from tqdm import tqdm

    if n <= 0:
        raise ValueError(f"n must be >= 1 (episodes to generate), got {n}")
    limit = len(imported) if imported is not None else attempt_limit(n, max_attempts)
    out = dataset_dir(root, cfg.name, split, cfg.scene.variant)
    if out.exists():
        raise DatasetError(f"{out} already exists; load it, or delete it to regenerate")
    if out.parent.is_dir():  # a killed writer's half-written folder (the lock is ours now)
        sweep_temporaries(out.parent, split)
    fp_demo, fp_data = config_fingerprint(cfg), config_fingerprint(cfg, with_noise=True)
    tag = "imported" if imported is not None else fp_demo
    demo_dir = Path(originals) / tag / split
    parts = out.parent / f".{split}.parts-{fp_data}"
    for d in (demo_dir, parts):
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".write-test-{os.getpid()}"  # own name: other levels share demo_dir
        try:
            probe.write_text("ok")
            probe.unlink()
        except OSError as err:
            raise DatasetError(f"cannot write to {d} ({err}); choose a writable root") from err
    if imported is not None and len(imported) < n:
        raise DatasetError(f"asked for n={n} episodes but only {len(imported)} imported demos")

    def job(i):
        return dict(index=i, demo_seed=demo_seed(seed, split, i),
                    episode_seed=episode_seed(seed, split, i, cfg.name),
                    demo_path=str(demo_dir / f"demo_{i:05d}.npz"),
                    episode_path=str(parts / f"episode_{i:05d}.npz"),
                    imported=None if imported is None else imported[i])

    t0 = time.perf_counter()
    results: dict[int, dict] = {}
    done_before = {int(p.stem.split("_")[1]) for p in parts.glob("episode_*.npz")}
    next_index, bar = 0, tqdm(total=n, desc=f"{cfg.name}/{split}", disable=not progress)
    ctx = mp.get_context("spawn")
    pool = ctx.Pool(workers, initializer=_worker_init, initargs=(cfg,)) if workers > 1 else None
    if pool is None:
        _worker_init(cfg)
    try:
        while sum(r["success"] for r in results.values()) < n:
            missing = n - sum(r["success"] for r in results.values())
            batch = list(range(next_index, min(next_index + missing, limit)))
            if not batch:
                break
            next_index = batch[-1] + 1
            jobs = [job(i) for i in batch]
            it = pool.imap_unordered(_work, jobs) if pool else map(_work, jobs)
            for r in it:
                results[r["index"]] = r
                bar.update(int(r["success"]))
    finally:
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()
    good = sorted(i for i, r in results.items() if r["success"])[:n]
    if len(good) < n:
        raise DatasetError(f"only {len(good)} of {n} expert episodes succeeded in {len(results)} "
                           f"attempts (the expert fails too often here); allow more attempts with "
                           f"max_attempts=<n> (data.max_attempts for train.py)")
    episodes = [dict(np.load(parts / f"episode_{i:05d}.npz")) for i in good]
    attempted = [results[i] for i in sorted(results)]
    rets = np.array([r["return"] for r in attempted if r["success"] or r["length"]])
    lengths = np.array([r["length"] for r in attempted if r["length"]])
    wall = time.perf_counter() - t0
    summary = {
        "env": cfg.name, "scene": cfg.scene.variant, "split": split, "episodes": n, "attempted": len(attempted),
        "success_rate": float(np.mean([r["success"] for r in attempted])),
        "return_mean": float(rets.mean()), "return_se": json_number(mean_se(rets.tolist())[1]),
        "length_mean": float(lengths.mean()), "length_min": int(lengths.min()),
        "length_max": int(lengths.max()), "wall_s": wall, "workers": workers,
        "resumed_episodes": len(done_before),
    }
    meta = {
        "env": cfg.name, "scene": cfg.scene.variant, "split": split, "fingerprint": fp_data, "demo_fingerprint": fp_demo,
        "config": as_recorded(cfg), "seed": seed, "demo_seeds": [demo_seed(seed, split, i) for i in good],
        "episode_indices": good, "imported": imported is not None,
        "lengths": [int(len(e["action"])) for e in episodes],
        "returns": [float(np.sum(e["reward"])) for e in episodes],
        "code_version": code_version(), "summary": summary,
        "numerics": _numerics_record(attempted),
    }
    # the original demos of this split, merged (start states for environments and DAgger),
    # written *before* the dataset's one rename: a dataset that exists has its start states
    merged = [load_demos(demo_dir / f"demo_{i:05d}.npz")[0] for i in good]
    save_demos(merged, Path(originals) / tag / f"{split}.npz")
    write_dataset(out, episodes, meta, extra_files={"summary.json": json.dumps(summary, indent=1)})
    shutil.rmtree(parts, ignore_errors=True)
    return summary


def main(argv=None) -> None:
    """`python -m bimanual.demos env=high_noise [scene=reference] n=200 [n_val=50 workers=2 ...]`."""
    from bimanual import cli

    cfg = cli.compose_args(CONF_ROOT / "demos", "python -m bimanual.demos", __doc__, argv,
                           check=lambda c: load_env_config(str(c.env), scene=str(c.scene)))
    env_cfg = load_env_config(str(cfg.env), scene=str(cfg.scene))
    cpu_numerics.warn_if_unpinned("this dataset generation")  # meta.json says so too
    imported = load_demos(cfg.import_path) if cfg.import_path else None
    try:
        for split, n in (("train", cfg.n), ("val", cfg.n_val)):
            if n == 0 and split == "val":
                continue
            summary = build_dataset(env_cfg, split, int(n), cfg.root, cfg.originals, int(cfg.seed),
                                    int(cfg.workers), imported if split == "train" else None,
                                    bool(cfg.progress), float(cfg.lock_timeout_s),
                                    cfg.max_attempts)
            print(json.dumps(summary, indent=1))
    except (DatasetError, ValueError, FileNotFoundError) as err:
        cli.fail(str(err))


if __name__ == "__main__":
    main()
