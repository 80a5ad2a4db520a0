"""`make bench` (start-up): how long a command takes to answer `--help` or a bad setting.

Each command runs `--repeats` times as a fresh process (median wall seconds), side by side
with what every command paid before its settings were checked when the heavy libraries
loaded first (`python -c "import torch, torchrl, mujoco, dm_control.mjcf"`). Writes
outputs/bench/startup.json with the target (`TARGET_S` on 2 cores) beside the figures.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bimanual.machine import machine, write_report

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 2.0
COMMANDS = {
    "train_help": ["train.py", "--help"],
    "evaluate_help": ["evaluate.py", "--help"],
    "video_help": ["video.py", "--help"],
    "train_bad_value": ["train.py", "algo.lr=-1"],
    "train_typo": ["train.py", "alog=bc"],
    "evaluate_missing_run": ["evaluate.py", "run=outputs/no_such_run"],
}
HEAVY_IMPORTS = ["-c", "import torch, torchrl, mujoco, dm_control.mjcf"]


def wall_s(args: list[str], repeats: int) -> float:
    """Median wall seconds of `python <args>` as a fresh process, from the repository root."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/startup.json")
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args(argv)
    res = {"heavy_imports_s": wall_s(HEAVY_IMPORTS, args.repeats)}
    for name, cmd in COMMANDS.items():
        res[f"{name}_s"] = wall_s(cmd, args.repeats)
        print(f"{name:22s} {res[f'{name}_s']:6.2f} s   (heavy imports alone "
              f"{res['heavy_imports_s']:.2f} s)", flush=True)
    res = {k: round(v, 3) for k, v in res.items()}
    report = {"results": res, "target_s": TARGET_S, "repeats": args.repeats,
              "meets_targets": {k: v <= TARGET_S for k, v in res.items() if k != "heavy_imports_s"},
              "machine": machine()}
    write_report(report, args.out)


if __name__ == "__main__":
    main()
