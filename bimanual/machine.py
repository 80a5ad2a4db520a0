"""What a benchmark records of the machine it ran on, and how it writes its JSON.

Light on purpose (no simulator import): the GPU check runs on nodes that have the algorithm
stack but not necessarily MuJoCo.
"""
from __future__ import annotations

import importlib.metadata
import json
import platform
from pathlib import Path


def machine() -> dict:
    def version(name: str) -> str | None:
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return None

    from bimanual import cpu_numerics

    return {"python": platform.python_version(), "cpu": cpu_numerics.cpu_model(),
            "numerics_pinned": cpu_numerics.state()["pinned"],
            "mujoco": version("mujoco"), "torch": version("torch"), "threads": 1}


def write_report(report: dict, path: str) -> None:
    """Write a benchmark report as JSON (and echo it)."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))
