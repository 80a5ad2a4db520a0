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
        tag = config_fingerprint(env_cfg)  # validation demos are always our own
    else:
        tag = "imported" if dataset.meta.get("imported") else config_fingerprint(env_cfg)
    return load_demos(Path(cfg.data.originals) / tag / f"{split}.npz")
