"""Exporting an expert dataset to another project's file layout: robomimic's HDF5 file, or a
LeRobot v3.0 dataset folder (`bimanual.lerobot`, which also reads such a folder back in).

Other imitation-learning code bases read robomimic's layout, so `format=robomimic` turns one
dataset folder (`bimanual.dataset`) into one `.hdf5` file without touching the folder:

    data                       attrs: total (transitions), env_args (JSON string)
    data/demo_<i>              attrs: num_samples, seed (its original demo), source_episode
        obs/observation        [T, 36] float32, the observation the action was taken in
        next_obs/observation   [T, 36] float32, the observation that followed
        actions                [T, 18] float32
        rewards                [T]     float32
        dones                  [T]     uint8, 1 at the last step only
    mask/train, mask/valid     demo names (bytes); a seeded permutation of the demos, the first
                               round(valid_fraction * n) of it valid (at least one when
                               0 < valid_fraction and n >= 2), the train mask never empty

Demo i is episode i of the dataset, values copied exactly (float32, as stored). `env_args` names
the level, its noise config and the dataset's config fingerprints, and says that this is not a
robomimic env: robomimic cannot roll policies out from it.

NOT exported, because the dataset does not store them: simulator states (`states`; the start
states live in `data/original/`, not per step), images, named observation parts (the 36-D
vector is one key). Also left out: `terminated`/`truncated` (only their union, `dones`), the
per-step `step` index, and the dataset's checksums (checked before export, when verify=true).

`format=lerobot` writes a folder that LeRobot's `LeRobotDataset` loads (observation.state and
action named per component, next.reward, next.done, the task string, stats, a dataset card);
its layout, the fps choice and the import back are in `bimanual.lerobot`. It needs pyarrow:
`pip install -e .[lerobot]`.

`n` exports the first n episodes (default: all). The output is written beside `out` under a
temporary name and renamed into place when complete, so an `out` that exists is whole; an
existing `out` is replaced only with overwrite=true, and a folder only when it is an export
(its manifest `bimanual/source.json`): a folder of anything else is never replaced.

    python -m bimanual.export env=zero_noise format=robomimic out=exports/zero_noise.hdf5
    python -m bimanual.export env=high_noise format=lerobot n=50 out=exports/high_noise_lerobot
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bimanual.config import CONF_ROOT
from bimanual.files import atomic_dir, atomic_write
from bimanual.lerobot import require_pyarrow, write_lerobot

if TYPE_CHECKING:  # bimanual.dataset loads torch: only once the settings are checked
    from bimanual.dataset import ExpertDataset

__all__ = ["FORMATS", "ExportError", "write_robomimic", "export", "main"]

NOTE = ("exported from the bimanual benchmark; not a robomimic env: policies cannot be rolled "
        "out through robomimic from these env_args")


class ExportError(ValueError):
    """An export request that cannot be carried out (bad format, existing output, ...)."""


def valid_demos(n: int, valid_fraction: float, seed: int) -> set[int]:
    """Indices of the demos in mask/valid: deterministic in (n, valid_fraction, seed)."""
    if not 0.0 <= valid_fraction < 1.0:
        raise ExportError(f"valid_fraction must be in [0, 1), got {valid_fraction}")
    k = int(round(valid_fraction * n))
    if valid_fraction > 0 and n >= 2:
        k = min(max(k, 1), n - 1)  # a valid set when one is asked for, never an empty train set
    order = np.random.default_rng(seed).permutation(n)
    return {int(i) for i in order[:k]}


def _env_args(ds: ExpertDataset) -> str:
    meta = ds.meta
    return json.dumps({
        "env_name": f"bimanual/{meta['env']}",
        "type": None,
        "env_kwargs": {
            "noise_level": meta["env"], "split": meta["split"],
            "noise": meta.get("config", {}).get("noise"),
            "fingerprint": meta.get("fingerprint"),
            "demo_fingerprint": meta.get("demo_fingerprint"),
            "code_version": meta.get("code_version"),
        },
        "note": NOTE,
    }, sort_keys=True)


def write_robomimic(ds: ExpertDataset, path: Path, valid_fraction: float = 0.1,
                    split_seed: int = 0, **_) -> None:
    """Write `ds` to `path` (a new file) in robomimic's layout (see the module docstring)."""
    import h5py

    td = ds.data
    obs, nxt = td["observation"].numpy(), td["next", "observation"].numpy()
    act = td["action"].numpy()
    rew, done = td["next", "reward"].numpy().reshape(-1), td["next", "done"].numpy().reshape(-1)
    valid = valid_demos(ds.n_episodes, valid_fraction, split_seed)
    seeds = ds.meta.get("demo_seeds") or [-1] * ds.n_episodes
    sources = ds.meta.get("episode_indices") or list(range(ds.n_episodes))
    names = []
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        for i, sl in enumerate(ds.episode_slices()):
            name = f"demo_{i}"
            names.append(name)
            g = data.create_group(name)
            g.attrs["num_samples"] = sl.stop - sl.start
            g.attrs["seed"], g.attrs["source_episode"] = int(seeds[i]), int(sources[i])
            g.create_dataset("obs/observation", data=obs[sl])
            g.create_dataset("next_obs/observation", data=nxt[sl])
            g.create_dataset("actions", data=act[sl])
            g.create_dataset("rewards", data=rew[sl])
            g.create_dataset("dones", data=done[sl].astype(np.uint8))
        data.attrs["total"] = int(td.shape[0])
        data.attrs["env_args"] = _env_args(ds)
        as_bytes = lambda idx: np.array([names[i].encode() for i in idx], dtype="S")  # noqa: E731
        f.create_dataset("mask/train", data=as_bytes([i for i in range(len(names)) if i not in valid]))
        f.create_dataset("mask/valid", data=as_bytes(sorted(valid)))


# name -> writer(dataset, new path, **settings); robomimic writes one file, lerobot a folder
FORMATS = {"robomimic": write_robomimic, "lerobot": write_lerobot}
FOLDER_FORMATS = {"lerobot"}


def export(env: str, out: str | os.PathLike, fmt: str = "robomimic", split: str = "train",
           root: str | os.PathLike = "data/datasets", overwrite: bool = False,
           valid_fraction: float = 0.1, split_seed: int = 0, verify: bool = True,
           scene: str = "reference", n: int | None = None,
           originals: str | os.PathLike | None = "data/original") -> Path:
    """Export the first `n` episodes (None: all) of the dataset of (env, split) under `root`
    to `out`; returns the written path. Checks are done before anything is read or written;
    `out` appears only when complete."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown format {fmt!r}; valid: {', '.join(FORMATS)}")
    if fmt == "lerobot":
        require_pyarrow()
    if n is not None and n < 1:
        raise ExportError(f"n must be >= 1 (episodes to export) or null for all; got {n}")
    out = Path(out)
    if out.exists() and not overwrite:
        raise ExportError(f"{out} already exists; pass overwrite=true to replace it")
    if fmt in FOLDER_FORMATS:
        if out.exists() and not out.is_dir():
            raise ExportError(f"{out} is a file; format={fmt} writes a folder, e.g. "
                              f"{out.with_suffix('')}")
        # only an export is replaced: its manifest (bimanual/source.json) says it is one
        if out.is_dir() and any(out.iterdir()) and not (out / "bimanual" / "source.json").is_file():
            raise ExportError(f"{out} is not an export of this project (no bimanual/source.json), "
                              f"so overwrite=true does not replace it: choose another folder")
    elif out.is_dir():
        raise ExportError(f"{out} is a directory; give a file path, e.g. {out / f'{env}.hdf5'}")
    from bimanual.dataset import DatasetError, dataset_dir, load_dataset

    folder = dataset_dir(root, env, split, scene)
    if not (folder / "meta.json").exists():
        count = "n=200" if split == "train" else "n=200 n_val=50"
        raise DatasetError(f"no dataset at {folder}; generate it with "
                           f"`python -m bimanual.demos env={env} scene={scene} {count}`")
    held = json.loads((folder / "meta.json").read_text()).get("n_episodes")
    if n is not None and held is not None and n > held:
        raise ExportError(f"n={n} but {folder} holds {held} episodes; use n<={held} or n=null")
    ds = load_dataset(folder, n_episodes=n, verify=verify)
    out.parent.mkdir(parents=True, exist_ok=True)
    settings = dict(valid_fraction=valid_fraction, split_seed=split_seed, originals=originals)
    if fmt in FOLDER_FORMATS:
        with atomic_dir(out, replace=overwrite) as tmp:
            FORMATS[fmt](ds, tmp, **settings)
    else:
        with atomic_write(out) as tmp:
            FORMATS[fmt](ds, tmp, **settings)
    return out


def main(argv=None) -> None:
    """`python -m bimanual.export env=<level> format=robomimic|lerobot out=<path> [n=...]`."""
    from bimanual import cli

    cfg = cli.compose_args(CONF_ROOT / "export", "python -m bimanual.export", __doc__, argv)
    try:
        path = export(str(cfg.env), str(cfg.out), str(cfg.format), str(cfg.split), cfg.root,
                      bool(cfg.overwrite), float(cfg.valid_fraction), int(cfg.split_seed),
                      bool(cfg.verify), str(cfg.scene),
                      None if cfg.n is None else int(cfg.n), cfg.originals)
    except (ValueError, OSError) as err:  # ExportError, DatasetError, LeRobotError
        cli.fail(str(err))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
