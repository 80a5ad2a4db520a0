"""Atomic writes: a file (or folder) appears at its path complete, or not at all.

Everything is written to a temporary path beside the target (the same folder, hence the same
file system) and then renamed over it in one `os.replace`, so a reader, or a job killed
half-way, never sees half a file; a failure removes the temporary and leaves whatever was at
the target before untouched.

    with atomic_write(run_dir / "best_rollouts.npz") as tmp:
        np.savez(tmp, **arrays)                 # tmp keeps the suffix: numpy adds none
    write_json_atomic(run_dir / "results.json", results)
    with atomic_dir(folder) as tmp:             # a folder: tmp is a fresh empty one
        (tmp / "meta.json").write_text("{}")

Temporary names are hidden (a leading dot), unique per process and call
(`.<name>.tmp-<pid>-<random><suffix>`), so concurrent jobs writing the same target never
write into each other's temporaries (the last rename wins, each file complete) and a glob
such as `episode_*.npz` never matches one. Nothing is fsynced: the guarantee is against
readers and killed processes, not against a power cut.
"""
from __future__ import annotations

import ctypes
import json
import os
import secrets
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_write", "write_text_atomic", "write_json_atomic", "atomic_dir", "temp_path",
           "mark_made_by", "made_by", "check_replaceable", "NotOurs", "sweep_temporaries"]


def temp_path(path: str | os.PathLike, suffix: str | None = None) -> Path:
    """A fresh hidden name beside `path`: `.<name>.tmp-<pid>-<random><suffix>`; `suffix`
    defaults to the target's own (".npz" stays last: np.savez appends it to a path without)."""
    path = Path(path)
    suffix = path.suffix if suffix is None else suffix
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}{suffix}")


@contextmanager
def atomic_write(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside `path` for the body to write (np.savez, torch.save,
    h5py, `write_text`, ...); when the body returns, rename it over `path` (os.replace:
    atomic, replacing an existing file). On an exception the temporary is removed and the
    exception re-raised: `path` keeps its old content (or stays absent). The parent folder
    must exist. `suffix`: the temporary's ending (default: the target's suffix)."""
    tmp = temp_path(path, suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """`Path(path).write_text(text)`, atomically (see `atomic_write`)."""
    with atomic_write(path) as tmp:
        tmp.write_text(text)


def write_json_atomic(path: str | os.PathLike, obj, indent: int | None = 1) -> None:
    """`obj` as JSON (`json.dumps(obj, indent=indent)`) at `path`, atomically."""
    write_text_atomic(path, json.dumps(obj, indent=indent))


# ---------------------------------------------------------------------------- folders
def _exchange(a: Path, b: Path) -> bool:
    """Atomically exchange two paths (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    return fn(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), rename_exchange) == 0


def swap_in(tmp: Path, out: Path) -> None:
    """Put the complete folder `tmp` in place of the folder `out`: one atomic exchange where
    the OS offers it, else two renames (the old `out` is restored if the second fails)."""
    if not out.exists():
        os.rename(tmp, out)
        return
    if _exchange(tmp, out):
        shutil.rmtree(tmp)  # now the old folder
        return
    old = temp_path(out, suffix=".old")
    os.rename(out, old)
    try:
        os.rename(tmp, out)
    except OSError:
        os.rename(old, out)
        raise
    shutil.rmtree(old)


@contextmanager
def atomic_dir(path: str | os.PathLike, replace: bool = False) -> Iterator[Path]:
    """Yield a fresh empty temporary folder beside `path`; when the body returns, rename it
    to `path`. `replace=False`: one `os.replace` (fails if `path` is a non-empty folder);
    `replace=True`: an existing folder `path` is swapped out and removed (`swap_in`). On an
    exception (or a failed rename) the temporary folder is removed and the exception
    re-raised; `path` is untouched. The parent folder must exist."""
    path = Path(path)
    tmp = temp_path(path, suffix="")
    tmp.mkdir()
    try:
        yield tmp
        if replace:
            swap_in(tmp, path)
        else:
            os.replace(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------------ ownership
MADE_BY = ".made-by"  # in a folder a tool writes whole: which tool made it


class NotOurs(ValueError):
    """A folder a tool would replace that it did not make."""


def mark_made_by(folder: str | os.PathLike, tool: str) -> None:
    """Mark `folder` (being built) as made by `tool`: only `tool` ever replaces it."""
    (Path(folder) / MADE_BY).write_text(json.dumps({"tool": tool}))


def made_by(folder: str | os.PathLike) -> str | None:
    try:
        return json.loads((Path(folder) / MADE_BY).read_text()).get("tool")
    except (OSError, ValueError, AttributeError):
        return None


def check_replaceable(folder: str | os.PathLike, tool: str, setting: str = "out") -> None:
    """`folder` may be replaced by `tool` only if it does not exist, is empty, or `tool` made
    it (its marker says so): never a guess from the names of the files in it."""
    folder = Path(folder)
    if not folder.exists():
        return
    if not folder.is_dir():
        raise NotOurs(f"{setting}={folder} is a file, not a folder: choose another path")
    if any(folder.iterdir()) and made_by(folder) != tool:
        raise NotOurs(f"{setting}={folder} holds files that {tool} did not write (it has no "
                      f"{MADE_BY} marker of {tool}), so it is never replaced: choose another "
                      f"folder, or empty it yourself")


def sweep_temporaries(folder: str | os.PathLike, name: str, min_age_s: float = 0.0) -> list[Path]:
    """Remove the temporaries that killed writers of `folder/name` left (`temp_path`'s
    `.<name>.tmp-<pid>-<hex>...`): those whose process is gone here and that are at least
    `min_age_s` old (a writer on another machine of a shared file system has a pid this one
    cannot see: callers that hold no lock on `name` give an age). Called by the next job
    that owns `name`."""
    import time

    import re

    out = []
    for tmp in Path(folder).glob(f".{name}.tmp-*"):  # name "*": every target in the folder
        match = re.search(r"\.tmp-(\d+)-[0-9a-f]{8}", tmp.name)
        try:
            pid, age = int(match.group(1)), time.time() - tmp.lstat().st_mtime
        except (AttributeError, OSError):
            continue
        if pid == os.getpid() or _alive(pid) or age < min_age_s:
            continue
        if tmp.is_dir() and not tmp.is_symlink():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        out.append(tmp)
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
