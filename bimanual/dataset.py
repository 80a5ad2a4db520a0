"""Expert datasets on disk: TorchRL memory-mapped TensorDicts with metadata and a checksum.

Layout of one dataset folder (one per noise level and split):

    <root>/<env>/<split>/
        data/        TensorDict memmap, batch [transitions]: observation, action,
                     next/{observation, reward, done, terminated, truncated}, episode, step
        meta.json    format version, env name, config fingerprint, full env config, seeds,
                     code version, episode lengths/returns, sha256 of every data file

(o_t, a_t) are aligned: `action` was taken in `observation`, `next/observation` followed.
Writes go to a temporary folder renamed at the end, so a folder that exists is complete.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from bimanual.files import atomic_dir

FORMAT_VERSION = 1
SPLITS = ("train", "val")
# metadata about how the data was made (which commit, how long, which CPU kernels), not what
# it is: left out of the dataset's identity, so the same data made elsewhere is the same data
PROVENANCE_KEYS = ("code_version", "summary", "numerics", "source", "checksum", "meta_checksum")


def meta_checksum(meta: dict) -> str:
    """sha256 over the metadata that defines the dataset (episode lengths, returns, seeds,
    config, ...): an edited meta.json is detected as an edited array file is."""
    covered = {k: v for k, v in meta.items() if k not in PROVENANCE_KEYS}
    return hashlib.sha256(json.dumps(covered, sort_keys=True).encode()).hexdigest()


class DatasetError(ValueError):
    """A dataset is missing, damaged, or does not fit the request."""


def code_version() -> str:
    """The git commit of this checkout (plus '+dirty' when its code has changes), or
    'unknown'."""
    from bimanual.provenance import git, uncommitted_code

    head = git("rev-parse", "--short", "HEAD")
    return (head or "unknown") + ("+dirty" if head and uncommitted_code() else "")


def dataset_dir(root: str | os.PathLike, env_name: str, split: str, scene: str) -> Path:
    """`<root>/<scene variant>/<noise level>/<split>`: the two scenes' datasets never mix."""
    if split not in SPLITS:
        raise DatasetError(f"unknown split {split!r}; valid: {', '.join(SPLITS)}")
    return Path(root) / scene / env_name / split


def _checksum(folder: Path) -> dict[str, str]:
    out = {}
    for f in sorted(p for p in folder.rglob("*") if p.is_file()):
        h = hashlib.sha256()
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        out[str(f.relative_to(folder))] = h.hexdigest()
    return out


def episodes_to_tensordict(episodes: list[dict]) -> TensorDict:
    """Stack per-episode arrays (observation, action, next_observation, reward, terminated,
    truncated) into one flat transition TensorDict."""
    cat = lambda k, dt=torch.float32: torch.as_tensor(  # noqa: E731
        np.concatenate([e[k] for e in episodes]), dtype=dt)
    episode = torch.cat([torch.full((len(e["action"]),), i, dtype=torch.int64)
                         for i, e in enumerate(episodes)])
    step = torch.cat([torch.arange(len(e["action"]), dtype=torch.int64) for e in episodes])
    term = cat("terminated", torch.bool).reshape(-1, 1)
    trunc = cat("truncated", torch.bool).reshape(-1, 1)
    n = len(episode)
    return TensorDict({
        "observation": cat("observation"),
        "action": cat("action"),
        "episode": episode,
        "step": step,
        "next": TensorDict({
            "observation": cat("next_observation"),
            "reward": cat("reward").reshape(-1, 1),
            "terminated": term,
            "truncated": trunc,
            "done": term | trunc,
        }, batch_size=[n]),
    }, batch_size=[n])


def generation_lock(target: str | os.PathLike, timeout_s: float):
    """An exclusive lock for generating `target` (a dataset folder or cache file).

    One process generates while concurrent jobs (a multirun, several workers) wait and then
    load what it wrote. The lock is an OS advisory lock (`filelock`, fcntl on POSIX): a holder
    that dies releases it, so a stale lock file never blocks; a live holder is waited on for
    at most `timeout_s` seconds. Use it as a context manager."""
    from filelock import FileLock

    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    return _NamedLock(FileLock(str(target.parent / f".{target.name}.lock"), timeout=timeout_s))


class _NamedLock:
    """A `FileLock` whose timeout error names the lock file and what to do."""

    def __init__(self, lock):
        self.lock = lock

    def __enter__(self):
        from filelock import Timeout

        try:
            self.lock.acquire()
        except Timeout as err:
            raise DatasetError(
                f"waited {self.lock.timeout:.0f} s for {self.lock.lock_file}: another process is "
                f"still generating this data. Wait for it, raise the wait (data.lock_timeout_s; "
                f"lock_timeout_s for python -m bimanual.demos), or, if no "
                f"generation is running, delete {self.lock.lock_file}") from err
        return self

    def __exit__(self, *exc):
        self.lock.release()
        return False


def write_dataset(folder: Path, episodes: list[dict], meta: dict,
                  extra_files: dict[str, str] | None = None) -> Path:
    """Write atomically: everything goes to a temporary folder beside it, then one rename (so
    a folder that exists is complete; `bimanual.files.atomic_dir`). `extra_files`: name ->
    text, written beside meta.json."""
    folder = Path(folder)
    if folder.exists():
        raise DatasetError(f"{folder} already exists; delete it to regenerate, or load it")
    folder.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(folder) as tmp:
        td = episodes_to_tensordict(episodes)
        td.memmap_(tmp / "data")
        meta = dict(meta, format_version=FORMAT_VERSION, n_episodes=len(episodes),
                    n_transitions=int(td.shape[0]), checksum=_checksum(tmp / "data"))
        meta["meta_checksum"] = meta_checksum(meta)
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
        for name, text in (extra_files or {}).items():
            (tmp / name).write_text(text)
    return folder


def identity_checksum(meta: dict) -> str:
    """The sha256 a dataset's identity holds, from its metadata alone (the files' checksums
    and the metadata's own): so a committed `meta.json` says which data it describes."""
    files = json.dumps(meta.get("checksum", {}), sort_keys=True).encode()
    if meta.get("meta_checksum"):
        files += meta["meta_checksum"].encode()
    return hashlib.sha256(files).hexdigest()


def scene_of(meta: dict) -> str | None:
    """The scene variant a dataset was made in (older metadata has it only in its config)."""
    return meta.get("scene", meta.get("config", {}).get("scene", {}).get("variant"))


class ExpertDataset:
    """A validated dataset: `.data` (TensorDict, memory-mapped) and `.meta`."""

    def __init__(self, data: TensorDict, meta: dict, folder: Path):
        self.data, self.meta, self.folder = data, meta, folder

    @property
    def n_episodes(self) -> int:
        return int(self.meta["n_episodes"])

    def identity(self) -> dict:
        """What a result records of the data it was trained on: the config fingerprint and one
        sha256 over the files' checksums and the metadata's (equal only for byte-identical
        data and metadata; datasets from before the metadata had a checksum: the files'
        alone); `imported`: true for data read in from elsewhere (courses or a LeRobot
        dataset), absent otherwise."""
        return {"fingerprint": self.meta.get("fingerprint"),
                "checksum": identity_checksum(self.meta),
                "scene": scene_of(self.meta),
                "episodes": self.n_episodes,
                **({"imported": True} if self.meta.get("imported") else {})}

    def episode_slices(self) -> list[slice]:
        ends = np.cumsum(self.meta["lengths"])
        return [slice(int(e - n), int(e)) for e, n in zip(ends, self.meta["lengths"])]


def load_dataset(folder: str | os.PathLike, n_episodes: int | None = None,
                 expect_fingerprint: str | None = None, verify: bool = True) -> ExpertDataset:
    """Load and validate; keep the first `n_episodes` episodes (all when None)."""
    folder = Path(folder)
    meta_path = folder / "meta.json"
    if not meta_path.exists():
        raise DatasetError(f"no dataset at {folder} (missing meta.json); generate it with "
                           f"`python -m bimanual.demos env=<level> n=<episodes>`")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as err:
        raise DatasetError(f"{meta_path} is corrupt ({err}); delete {folder} and regenerate") from err
    if "meta_checksum" in meta and meta_checksum(meta) != meta["meta_checksum"]:
        raise DatasetError(f"{meta_path} was edited: its metadata no longer matches its checksum "
                           f"(meta_checksum); delete {folder} and regenerate it")
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{folder} has dataset format {meta.get('format_version')}, this code "
                           f"reads format {FORMAT_VERSION}; regenerate it with this code version")
    if expect_fingerprint is not None and meta.get("fingerprint") != expect_fingerprint:
        raise DatasetError(
            f"{folder} was generated with another scene/controller/task/expert config "
            f"(fingerprint {meta.get('fingerprint')}, expected {expect_fingerprint}); regenerate "
            f"it for this config or select the matching env")
    if verify:
        actual = _checksum(folder / "data") if (folder / "data").exists() else {}
        if actual != meta.get("checksum"):
            bad = sorted(set(actual.items()) ^ set(meta.get("checksum", {}).items()))
            names = sorted({k for k, _ in bad})[:5]
            raise DatasetError(f"{folder} is corrupt: checksum mismatch in {names}; delete the "
                               f"folder and regenerate it")
    try:
        data = TensorDict.load_memmap(folder / "data")
    except Exception as err:  # noqa: BLE001 - any read failure means a broken dataset
        raise DatasetError(f"{folder}/data cannot be read ({err}); regenerate the dataset") from err
    available = int(meta["n_episodes"])
    if n_episodes is not None:
        if n_episodes < 1:
            raise DatasetError(f"demos must be >= 1, got {n_episodes}")
        if n_episodes > available:
            scene = scene_of(meta) or "reference"
            raise DatasetError(f"asked for {n_episodes} demos but {folder} holds {available}; "
                               f"use demos<={available}, or regenerate it with more: move "
                               f"{folder} away, then `python -m bimanual.demos "
                               f"env={meta.get('env', '<level>')} scene={scene} n={n_episodes}` "
                               f"(with the same root=)")
        end = int(np.sum(meta["lengths"][:n_episodes]))
        data = data[:end]
        meta = dict(meta, n_episodes=n_episodes, lengths=meta["lengths"][:n_episodes])
    return ExpertDataset(data, meta, folder)

