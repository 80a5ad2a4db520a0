"""The closing table of a multirun: every job's state (done, kept as finished, failed with its
one-line reason), its run folder, and the command that reports on them.

A Hydra callback (`hydra.callbacks.job_summary` in `conf/train/config.yaml`). Jobs may run in
other processes (joblib, submitit, Slurm), so each job appends one JSON line to a file in the
sweep folder and the sweep's own process prints the table. Hydra skips `on_multirun_end`
when a job failed, so the entry point prints a table left behind when it exits (`flush`).
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

from hydra.core.utils import JobStatus
from hydra.experimental.callback import Callback

STATUS_FILE = "BIMANUAL_MULTIRUN_STATUS"  # environment: this sweep's status file
STARTED = "BIMANUAL_MULTIRUN_STARTED"     # environment: when it started (epoch seconds)


class JobSummary(Callback):
    def on_multirun_start(self, config, **kwargs) -> None:
        sweep = Path(str(config.hydra.sweep.dir))
        sweep.mkdir(parents=True, exist_ok=True)
        path = sweep / f".multirun-{os.getpid()}-{time.time_ns()}.jsonl"
        path.touch()
        os.environ[STATUS_FILE] = str(path)
        os.environ[STARTED] = repr(time.time())

    def on_job_end(self, config, job_return, **kwargs) -> None:
        path = os.environ.get(STATUS_FILE)
        if not path:
            return
        run_dir = Path(str(job_return.hydra_cfg.hydra.runtime.output_dir))
        results = run_dir / "results.json"
        if job_return.status == JobStatus.FAILED:
            state, detail = "failed", str(job_return._return_value).strip().splitlines()[0]
        elif results.exists() and results.stat().st_mtime < float(os.environ.get(STARTED, "0")):
            state, detail = "kept as finished", ""
        else:
            state, detail = "done", ""
        line = json.dumps({"job": job_return.hydra_cfg.hydra.job.num, "state": state,
                           "overrides": list(job_return.overrides), "run": str(run_dir),
                           "detail": detail})
        with open(path, "a") as fh:  # one short line per write: appends do not interleave
            fh.write(line + "\n")

    def on_multirun_end(self, config, **kwargs) -> None:
        flush()


def table(records: list[dict], sweep: Path) -> str:
    lines = [f"{'job':>4}  {'state':<17} run folder / reason"]
    for r in sorted(records, key=lambda r: r["job"]):
        lines.append(f"{r['job']:>4}  {r['state']:<17} {r['run']}")
        if r["detail"]:
            lines.append(f"{'':>4}  {'':<17} {r['detail']}")
    counts = {s: sum(r["state"] == s for r in records) for s in ("done", "kept as finished", "failed")}
    runs = os.path.commonpath([r["run"] for r in records]) if records else sweep
    lines.append(", ".join(f"{n} {s}" for s, n in counts.items()) + f"; report: "
                 f"python -m sweeps.report runs={runs}")
    return "\n".join(lines)


def flush() -> None:
    """Print the table of this process's sweep, if one is pending, and forget it."""
    path = os.environ.pop(STATUS_FILE, None)
    os.environ.pop(STARTED, None)
    if not path or not Path(path).exists():
        return
    records = [json.loads(ln) for ln in Path(path).read_text().splitlines() if ln.strip()]
    Path(path).unlink(missing_ok=True)
    print(table(records, Path(path).parent), flush=True)
