"""The interop tests' second Python: a Python 3.12 venv with LeRobot (tests/interop/requirements.txt),
built on first use and reused while its stamp matches the requirements.

    python tests/interop/lerobot_venv.py        # build (or check) it; prints its python

Python 3.12 is found as $LEROBOT_PYTHON, `python3.12` on PATH, or a pyenv 3.12 install. The
install is network-bound (LeRobot's torch with its CUDA libraries is a few GB); with
$LEROBOT_TORCH_INDEX set (e.g. PyTorch's CPU wheel index, where reachable) torch and torchvision
come from there first.
"""
from __future__ import annotations

import glob
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
VENV = ROOT / ".venv-lerobot"  # git-ignored (.venv*/)
REQUIREMENTS = Path(__file__).with_name("requirements.txt")
STAMP = VENV / ".installed"


def python312() -> str | None:
    """A Python 3.12 interpreter that runs, or None."""
    candidates = [os.environ.get("LEROBOT_PYTHON"), "python3.12",
                  *sorted(glob.glob(os.path.expanduser("~/.pyenv/versions/3.12*/bin/python3.12")))]
    for c in filter(None, candidates):
        try:
            got = subprocess.run([c, "-c", "import sys; print(sys.version_info[:2] == (3, 12))"],
                                 capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.SubprocessError):
            continue
        if got.returncode == 0 and got.stdout.strip() == "True":
            return c
    return None


def ensure(log=print) -> Path:
    """The venv's python, building the venv when missing or its stamp is stale."""
    python = VENV / "bin" / "python"
    wanted = REQUIREMENTS.read_text()
    if python.exists() and STAMP.exists() and STAMP.read_text() == wanted:
        return python
    base = python312()
    if base is None:
        raise RuntimeError("the interop tests need Python 3.12 (LeRobot 0.7.1 requires it): "
                           "install it or set LEROBOT_PYTHON=<path to python3.12>")
    pip = [str(python), "-m", "pip", "install", "--quiet"]
    steps = [] if python.exists() else [[base, "-m", "venv", str(VENV)]]
    if os.environ.get("LEROBOT_TORCH_INDEX"):
        steps.append(pip + ["torch", "torchvision", "--index-url", os.environ["LEROBOT_TORCH_INDEX"]])
    steps.append(pip + ["-r", str(REQUIREMENTS)])
    for cmd in steps:
        log(f"$ {' '.join(cmd)}")
        got = subprocess.run(cmd, capture_output=True, text=True)
        if got.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{got.stdout[-3000:]}{got.stderr[-3000:]}")
    STAMP.write_text(wanted)
    return python


if __name__ == "__main__":
    print(ensure(log=lambda m: print(m, file=sys.stderr)))
