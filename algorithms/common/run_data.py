"""What a run learns from and starts its episodes at: its expert dataset, the held-out split
and the original demos whose post-grasp states start training and evaluation rollouts.

A missing split is generated on first use (`data.generate_if_missing`), safely when
concurrent jobs need the same one; training, re-evaluation and videos all go through here,
so they see the same data.
"""
from __future__ import annotations

import logging
from pathlib import Path

from algorithms.common.run_settings import ConfigError
from algorithms.common.validation import HeldOut
from bimanual import starts
from bimanual.course import load_demos
from bimanual.dataset import dataset_dir, load_dataset
from bimanual.demos import config_fingerprint, ensure_dataset

log = logging.getLogger("train")


def ensure_split(cfg, env_cfg, split: str, n: int) -> None:
    """Generate a missing dataset split (safe when concurrent jobs need the same one)."""
    folder = dataset_dir(cfg.data.root, env_cfg.name, split, env_cfg.scene.variant)
    if (folder / "meta.json").exists():
        return
    if not cfg.data.generate_if_missing:
        raise ConfigError(f"no dataset at {folder}; generate it with `python -m bimanual.demos "
                          f"env={env_cfg.name} scene={env_cfg.scene.variant} n={n}` or set "
                          f"data.generate_if_missing=true")
    log.info("dataset %s is missing: generating %d expert episodes (or waiting for the job "
             "that is)", folder, n)
    ensure_dataset(env_cfg, split, n, cfg.data.root, cfg.data.originals, seed=0,
                   workers=int(cfg.data.workers), lock_timeout_s=float(cfg.data.lock_timeout_s),
                   max_attempts=cfg.data.get("max_attempts"))  # absent in older runs' configs


def load_expert_data(cfg, env_cfg):
    """The run's first `demos` expert episodes of the training split."""
    folder = dataset_dir(cfg.data.root, env_cfg.name, "train", env_cfg.scene.variant)
    ensure_split(cfg, env_cfg, "train", max(int(cfg.demos), int(cfg.data.generate_n)))
    return load_dataset(folder, n_episodes=int(cfg.demos),
                        expect_fingerprint=config_fingerprint(env_cfg, with_noise=True))


def load_heldout(cfg, env_cfg, dataset):
    """The validation split's expert transitions for `eval.validation` (generated on first
    use, as `eval.starts=val` generates its demos), or None when it is off."""
    if not cfg.eval.validation:
        return None
    if int(cfg.eval.val_rows) < 1:
        raise ConfigError(f"eval.val_rows={cfg.eval.val_rows} must be >= 1 (or set "
                          f"eval.validation=false)")
    ensure_split(cfg, env_cfg, "val", int(cfg.data.generate_n_val))
    val = load_dataset(dataset_dir(cfg.data.root, env_cfg.name, "val", env_cfg.scene.variant),
                       expect_fingerprint=config_fingerprint(env_cfg, with_noise=True))
    return HeldOut.from_data(val.data, dataset.data["action"], int(cfg.eval.val_rows))


def start_demos(cfg, env_cfg, dataset, split: str):
    """The original demos of a split whose post-grasp states start episodes: `train` (the
    training demos; training rollouts and, as in the paper, evaluation) or `val` (held out)."""
    if split == "val":
        ensure_split(cfg, env_cfg, "val", int(cfg.data.generate_n_val))
    return load_demos(Path(cfg.data.originals) / demo_tag(env_cfg, dataset, split) / f"{split}.npz")


def demo_tag(env_cfg, dataset, split: str) -> str:
    """The folder of a split's original demos under `data.originals`: the scene's fingerprint,
    or `imported` for a training set built on imported demos (validation demos are always
    our own)."""
    if split != "val" and dataset.meta.get("imported"):
        return "imported"
    return config_fingerprint(env_cfg)


# ------------------------------------------------------------------- evaluation starts
STARTS_FILE = "starts.json"  # in a run folder: the original demos its evaluations start from


def read_starts_record(run_dir: Path) -> dict | None:
    import json

    path = Path(run_dir) / STARTS_FILE
    if not path.exists():
        return None
    try:
        rec = json.loads(path.read_text())
        if len(rec["demo_seeds"]) != len(rec["checksums"]) or not rec["demo_seeds"]:
            raise ValueError("demo_seeds and checksums differ in length")
        return rec
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"{path} cannot be read ({' '.join(str(err).split())[:200]}); delete "
                          f"it, and the run's data gives the starts instead") from None


def evaluation_starts(cfg, env_cfg, run_dir: Path, split: str, seed: int, k: int,
                      rollouts: int) -> starts.Starts:
    """The starts of evaluation k's first `rollouts` rollouts under `seed`, for a run that
    exists (`run_dir` with its config `cfg`). With the run's `starts.json`: from the local
    original demos where they are the run's, else regenerated from the recorded seeds (no
    expert episodes are run); without it (runs from before it was written), from the run's
    data (generated if missing)."""
    record = read_starts_record(run_dir)
    local = dataset_dir(cfg.data.root, env_cfg.name, "train", env_cfg.scene.variant)
    if record is None and split == "train" and not (local / "meta.json").exists():
        return benchmark_starts(cfg, env_cfg, run_dir, seed, k, rollouts)
    if record is None or record["split"] != split:
        dataset = load_expert_data(cfg, env_cfg)
        source = f"the local data ({dataset.folder})"
        recorded = _recorded_identity(run_dir)
        if recorded is not None:
            same = recorded.get("checksum") == dataset.identity()["checksum"]
            source += (", of the run's identity" if same else
                       ", of another identity than the run's")
        return starts.Starts(start_demos(cfg, env_cfg, dataset, split), source, [], False)
    try:
        return starts.from_record(record, cfg.data.originals, env_cfg, seed, k, rollouts)
    except ValueError as err:
        raise ConfigError(f"{run_dir / STARTS_FILE}: {err}") from None


def benchmark_starts(cfg, env_cfg, run_dir: Path, seed: int, k: int, rollouts: int):
    """For a record from before `starts.json`, on a machine without its data: the starts of
    the benchmark's expert set at its level (by seed, from the committed metadata), the few
    needed regenerated; the source says whether that set is the run's (its identity)."""
    from bimanual import benchmark

    try:
        record = benchmark.protocol_record(env_cfg, cfg.data.root)
    except ValueError as err:
        raise ConfigError(f"{run_dir}: no starts.json and no data; {err}") from None
    found = starts.from_record(record, cfg.data.originals, env_cfg, seed, k, rollouts)
    recorded = _recorded_identity(run_dir)
    same = recorded is not None and recorded.get("checksum") == record["identity"]
    found.source += (f", of the benchmark's expert set ({record['meta']}), "
                     + ("the run's own data" if same else "of another identity than the run's"))
    return found


def _recorded_identity(run_dir: Path) -> dict | None:
    """The identity of the data a finished run trained on (results.json), if it says."""
    import json

    try:
        return json.loads((Path(run_dir) / "results.json").read_text()).get("dataset_identity")
    except (OSError, ValueError, AttributeError):
        return None
