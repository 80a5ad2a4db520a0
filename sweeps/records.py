"""Copy finished runs' records into a folder that can be committed, in the same layout.

    python -m sweeps.records outputs/runs results/cpu [--only bc/zero_noise/cpu]
    python -m sweeps.records data/datasets results/expert --expert

A record is what the report needs to regenerate its numbers without training:
`results.json`, `config.yaml` and `best_rollouts.npz` (stored compressed), plus the best
evaluation's policy `best.pt` when it is under 5 MB, so that `evaluate.py` and `video.py` work
on the record; the resumable checkpoint, logs and videos stay behind.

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

FILES = ("results.json", "config.yaml")
POLICY = "best.pt"
POLICY_MAX_BYTES = 5 * 1024 * 1024  # larger policies (Diffusion's U-Net) stay with the run


def copy_record(run: Path, dest: Path) -> bool:
    """Copy one finished run's record to `dest`; False when it was already there unchanged."""
    from bimanual.files import atomic_write  # lazy: importing bimanual loads torch
    dest.mkdir(parents=True, exist_ok=True)
    changed = False
    for name in FILES:
        src, dst = run / name, dest / name
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            with atomic_write(dst) as tmp:
                shutil.copyfile(src, tmp)
            changed = True
    samples = run / "best_rollouts.npz"
    if samples.exists() and (changed or not (dest / samples.name).exists()):
        with np.load(samples) as data, atomic_write(dest / samples.name) as tmp:
            np.savez_compressed(tmp, **{k: data[k] for k in data.files})
    policy, kept = run / POLICY, dest / POLICY
    if policy.exists() and policy.stat().st_size < POLICY_MAX_BYTES:
        if not kept.exists() or kept.read_bytes() != policy.read_bytes():
            with atomic_write(kept) as tmp:
                shutil.copyfile(policy, tmp)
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
    p.add_argument("dest", type=Path, help="where the records go (e.g. results/cpu)")
    p.add_argument("--only", default=None, help="a sub-path of runs to copy (e.g. bc/zero_noise/cpu)")
    p.add_argument("--expert", action="store_true",
                   help="runs is a datasets folder (data/datasets): copy each dataset's metadata")
    args = p.parse_args(argv)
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
    for run in done:
        changed = copy_record(run, args.dest / run.relative_to(args.runs))
        print(f"{'copied' if changed else 'unchanged'}: {run}")
    print(f"{len(done)} finished runs under {root}")


if __name__ == "__main__":
    main()
