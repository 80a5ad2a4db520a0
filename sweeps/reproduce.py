"""Check on this machine that a committed record is made again bit for bit.

    python -m sweeps.reproduce results/paper/bc/zero_noise/paper/demos200_seed0

Runs the record's own command (its overrides, as `results.json` stores them) in a scratch run
directory up to its first evaluation (`stop_after_evals=1`), generating the training data on
the way if this machine lacks it, then compares: the dataset's identity (one sha256 over every
data file's checksum) with the record's, and the first evaluation's mean return, its standard
error and success rate with the record's, to the last bit. Prints one line per check; exits 0
when both match, 1 when one differs (with what the record and this machine report about their
CPU numerics), 2 on bad input. Costs the dataset generation (minutes; none when the dataset is
already here) and training up to the first evaluation.
"""
from __future__ import annotations

import json
import tempfile
import subprocess
import sys
from pathlib import Path

from bimanual import cli

ROOT = Path(__file__).resolve().parents[1]
# overrides that name where a run writes, not what it computes: this check chooses its own
WHERE = ("hydra.run.dir", "hydra.sweep.dir", "progress", "stop_after_evals", "checkpoint_every")


def record_command(results: dict, run_dir: Path, data_root: str | None) -> list[str]:
    overrides = [o for o in results.get("overrides") or []
                 if o.split("=", 1)[0].lstrip("+~") not in WHERE]
    if data_root:
        overrides = [o for o in overrides if not o.startswith(("data.root=", "data.originals="))]
        overrides += [f"data.root={data_root}/datasets", f"data.originals={data_root}/original"]
    return [sys.executable, str(ROOT / "train.py"), *overrides,
            cli.quote_value(f"hydra.run.dir={run_dir}"), "stop_after_evals=1",
            "progress=false"]


def main(argv: list[str] | None = None) -> int:
    p = cli.ArgParser(prog="python -m sweeps.reproduce", description=__doc__,
                      formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    p.add_argument("record", type=Path, help="a record folder (holds results.json)")
    p.add_argument("--work", type=Path, default=ROOT / "outputs" / "reproduce",
                   help="scratch folder for the run (default: outputs/reproduce)")
    p.add_argument("--data", default=None,
                   help="data folder (datasets/ and original/ inside); default: the record's")
    args = p.parse_args(argv)
    try:
        results = json.loads((args.record / "results.json").read_text())
    except (OSError, ValueError) as err:
        cli.fail(f"{args.record}/results.json cannot be read ({err}); give a record folder, "
                 f"e.g. results/paper/bc/zero_noise/paper/demos200_seed0")
    args.work.mkdir(parents=True, exist_ok=True)
    name = "_".join(args.record.resolve().parts[1:][-5:])
    run_dir = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=args.work)) / "run"  # its own, new
    cmd = record_command(results, run_dir, args.data)
    print("running:", " ".join(cmd[1:]), flush=True)
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        print((out.stderr or out.stdout).strip()[-2000:], file=sys.stderr)
        cli.fail(f"the record's command failed (exit {out.returncode}); see above")
    return compare(results, run_dir)


def compare(results: dict, run_dir: Path) -> int:
    from omegaconf import OmegaConf

    from algorithms.common import checkpoint
    from bimanual.dataset import dataset_dir, load_dataset

    cfg = OmegaConf.load(run_dir / "config.yaml")
    data = load_dataset(dataset_dir(cfg.data.root, cfg.env.name, "train", cfg.env.scene.variant))
    ident, held = data.identity()["checksum"], (results.get("dataset_identity") or {}).get("checksum")
    first = checkpoint.load(run_dir / "checkpoint.pt")["evaluations"][0]
    stored = results["evaluations"][0]
    keys = ("return_mean", "return_se", "success_rate")
    got = {k: (first[k] if first[k] == first[k] else None) for k in keys}  # NaN se -> null
    same_data, same_eval = ident == held, all(got[k] == stored.get(k) for k in keys)
    print(f"dataset identity {ident[:16]}: " + (
        "matches the record" if same_data else f"differs from the record's {str(held)[:16]}"))
    print(f"evaluation 1 at step {first['step']}: return {got['return_mean']!r}, se "
          f"{got['return_se']!r}, success {got['success_rate']!r}: " + (
              "bit-identical to the record" if same_eval else
              f"differs from the record's {stored.get('return_mean')!r}, "
              f"{stored.get('return_se')!r}, {stored.get('success_rate')!r}"))
    if not (same_data and same_eval):
        from bimanual import provenance

        for why in provenance.why_not_reproduced(results.get("code"), provenance.code_version()):
            print(f"  (why not: {why})")
    return 0 if same_data and same_eval else 1


if __name__ == "__main__":
    sys.exit(main())
