"""Copy finished runs' records into a folder that can be committed, in the same layout.

    python -m sweeps.records outputs/runs results/cpu [--only bc/zero_noise/cpu]
    python -m sweeps.records data/datasets results/expert --expert

A record is what the report needs to regenerate its numbers without training:
`results.json`, `config.yaml`, `starts.json` (the evaluation starts' seeds and checksums) and
`best_rollouts.npz` (stored compressed), plus the best evaluation's policy folder `policy/`
(`model.safetensors` + `config.json`, data only) when it is under 5 MB, so that `evaluate.py`
and `video.py` work on the record with no training data; the resumable checkpoint, logs and
videos stay behind. Each file is checked before it is copied (a policy is read back as data,
its tensors against their checksum); a run whose files do not read is skipped with a line
naming it, and nothing of it is copied.

    python -m sweeps.records --convert results/     # best.pt of older records -> policy/

An expert record (`--expert`) is a dataset's `meta.json` and `summary.json` (its config,
fingerprint, checksums, every episode's return and length, the expert's success rate), in
the datasets' layout `<scene>/<level>/<split>/`: what the report normalises returns by, so
that it works on a fresh clone without the datasets. Unfinished runs are skipped; a record already there is replaced only when
its run has changed. `python -m sweeps.report runs=results/cpu` then works on the copies.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np

FILES = ("results.json", "config.yaml", "starts.json")  # starts.json: absent in older runs
POLICY_MAX_BYTES = 5 * 1024 * 1024  # larger policies (Diffusion's U-Net) stay with the run


class BadRecord(ValueError):
    """A run whose files cannot be read back: nothing of it is copied."""


def check_run(run: Path) -> dict:
    """Read back everything a record would copy from `run`, as data only; returns
    {"policy": the policy folder or None, "samples": the rollouts' arrays or None}, or a
    BadRecord naming the file."""
    import json

    from omegaconf import OmegaConf

    from algorithms.common import policy_file
    from algorithms.common.checkpoint import CheckpointError

    try:
        json.loads((run / "results.json").read_text())
        OmegaConf.load(run / "config.yaml")
        if (run / "starts.json").exists():
            json.loads((run / "starts.json").read_text())
    except Exception as err:  # noqa: BLE001 - any damage: the run is skipped, named
        raise BadRecord(f"{run}: a file does not read ({' '.join(str(err).split())[:200]})") from None
    samples = None
    if (run / "best_rollouts.npz").exists():
        try:
            with np.load(run / "best_rollouts.npz", allow_pickle=False) as data:
                samples = {k: data[k] for k in data.files}
        except Exception as err:  # noqa: BLE001 - truncated, not a zip, a pickle
            raise BadRecord(f"{run / 'best_rollouts.npz'} does not read "
                            f"({' '.join(str(err).split())[:200]})") from None
    folder = run / policy_file.FOLDER
    policy = None
    if policy_file.is_policy_folder(folder):
        size = sum(p.stat().st_size for p in folder.iterdir())
        if size < POLICY_MAX_BYTES:
            try:
                policy_file.read_tensors(folder, policy_file.read_config(folder))
            except CheckpointError as err:
                raise BadRecord(str(err)) from None
            policy = folder
    return {"policy": policy, "samples": samples}


def copy_record(run: Path, dest: Path) -> bool:
    """Copy one finished run's record to `dest`, after reading all of it back (BadRecord:
    nothing copied); False when it was already there unchanged."""
    from algorithms.common import policy_file
    from bimanual.files import atomic_dir, atomic_write  # lazy: importing bimanual loads torch

    checked = check_run(run)
    dest.mkdir(parents=True, exist_ok=True)
    changed = False
    for name in FILES:
        src, dst = run / name, dest / name
        if src.exists() and (not dst.exists() or dst.read_bytes() != src.read_bytes()):
            with atomic_write(dst) as tmp:
                shutil.copyfile(src, tmp)
            changed = True
    samples = checked["samples"]
    if samples is not None and (changed or not (dest / "best_rollouts.npz").exists()):
        with atomic_write(dest / "best_rollouts.npz") as tmp:
            np.savez_compressed(tmp, **samples)
    if checked["policy"] is not None:
        src, kept = checked["policy"], dest / policy_file.FOLDER
        same = kept.is_dir() and all(
            (kept / f).is_file() and (kept / f).read_bytes() == (src / f).read_bytes()
            for f in (policy_file.WEIGHTS, policy_file.CONFIG))
        if not same:
            with atomic_dir(kept, replace=True) as tmp:
                for f in (policy_file.WEIGHTS, policy_file.CONFIG):
                    shutil.copyfile(src / f, tmp / f)
            changed = True
    return changed


def copy_expert_records(datasets: Path, dest: Path) -> list[Path]:
    """Copy every dataset's meta.json and summary.json under `datasets` to `dest`."""
    from bimanual.files import atomic_write

    out = []
    # a dataset folder holds meta.json beside summary.json (the memory-mapped TensorDict
    # inside it has meta.json files of its own)
    for meta in sorted(m for m in datasets.rglob("meta.json") if (m.parent / "summary.json").exists()):
        rel = meta.parent.relative_to(datasets)
        for name in ("meta.json", "summary.json"):
            src, dst = meta.parent / name, dest / rel / name
            if src.exists() and (not dst.exists() or dst.read_bytes() != src.read_bytes()):
                dst.parent.mkdir(parents=True, exist_ok=True)
                with atomic_write(dst) as tmp:
                    shutil.copyfile(src, tmp)
        out.append(dest / rel)
    return out


def main(argv=None) -> None:
    from bimanual import cli  # lazy: importing bimanual loads torch

    p = cli.ArgParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", type=Path, help="a folder of train.py runs (e.g. outputs/runs)")
    p.add_argument("dest", type=Path, nargs="?", default=None,
                   help="where the records go (e.g. results/cpu)")
    p.add_argument("--only", default=None, help="a sub-path of runs to copy (e.g. bc/zero_noise/cpu)")
    p.add_argument("--expert", action="store_true",
                   help="runs is a datasets folder (data/datasets): copy each dataset's metadata")
    p.add_argument("--convert", action="store_true",
                   help="rewrite each best.pt under runs (the policy format before policy "
                        "folders), read as data only, as policy/, in place")
    args = p.parse_args(argv)
    if args.convert:
        convert_all(args.runs)
        return
    if args.dest is None:
        p.error("give the folder the records go to (dest)")
    if args.expert:
        if not args.runs.is_dir():
            print(f"error: {args.runs} is not a folder of datasets", file=sys.stderr)
            sys.exit(2)
        for d in copy_expert_records(args.runs, args.dest):
            print(f"expert record: {d}")
        return
    root = args.runs / args.only if args.only else args.runs
    if not root.is_dir():
        print(f"error: {root} is not a folder of runs", file=sys.stderr)
        sys.exit(2)
    done = sorted(r.parent for r in root.rglob("results.json"))
    bad = 0
    for run in done:
        try:
            changed = copy_record(run, args.dest / run.relative_to(args.runs))
        except BadRecord as err:
            print(f"skipped: {err}", file=sys.stderr)
            bad += 1
            continue
        print(f"{'copied' if changed else 'unchanged'}: {run}")
    print(f"{len(done)} finished runs under {root}" + (f", {bad} skipped (named above)" if bad else ""))
    if bad:
        sys.exit(2)


def convert_all(root: Path) -> None:
    """`--convert`: every best.pt under `root` becomes a policy folder beside it."""
    from algorithms.common import policy_file
    from algorithms.common.checkpoint import CheckpointError

    found = sorted(p.parent for p in Path(root).rglob("best.pt"))
    bad = 0
    for run in found:
        try:
            policy_file.convert_legacy(run)
            print(f"converted: {run / policy_file.FOLDER}")
        except (CheckpointError, OSError, ValueError) as err:
            print(f"skipped: {run}: {err}", file=sys.stderr)
            bad += 1
    print(f"{len(found) - bad} of {len(found)} policies converted under {root}")
    if bad:
        sys.exit(2)


if __name__ == "__main__":
    main()
