"""The interop Python: a Python 3.12 venv with LeRobot (tests/interop/requirements.txt) and this
project beside it, at the lock's versions (requirements.lock) except torch and its CUDA
libraries, which stay LeRobot's (LeRobot 0.7.1 caps torch below 2.16; the lock has 2.16). Built
on first use and reused while its stamp matches the requirements and the lock.

    python tests/interop/lerobot_venv.py        # build (or check) it; prints its python

Two venvs remain because neither can host the other's pins: the project's is Python 3.11 with
torch 2.16 (LeRobot 0.7.1 needs Python >= 3.12 and torch < 2.16). This one holds both, so
`lerobot-train`, `lerobot-eval --env.type=bimanual` and `evaluate.py policy=lerobot:<folder>`
run in it. Its numpy, MuJoCo and dm_control are the lock's, so the simulation is the same.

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
LOCK = ROOT / "requirements.lock"
PLUGIN = ROOT / "plugins" / "lerobot_env_bimanual"
STAMP = VENV / ".installed"
KEEP_LEROBOTS = ("torch", "torchvision", "torchaudio", "triton", "nvidia-", "cuda-")


def lock_constraints() -> str:
    """requirements.lock as pip constraints, without the torch family (LeRobot's stays)."""
    keep = [ln for ln in LOCK.read_text().splitlines()
            if ln and not ln.startswith("#") and "==" in ln
            and not ln.lower().startswith(KEEP_LEROBOTS) and not ln.startswith("bimanual")]
    return "\n".join(keep) + "\n"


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
    constraints = lock_constraints()
    wanted = REQUIREMENTS.read_text() + constraints + (PLUGIN / "pyproject.toml").read_text()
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
    VENV.mkdir(exist_ok=True)
    (VENV / "constraints.txt").write_text(constraints)
    steps.append(pip + ["-e", f"{ROOT}[lerobot,test]", "-r", str(REQUIREMENTS),
                        "-c", str(VENV / "constraints.txt")])
    steps.append(pip + ["--no-deps", "-e", str(PLUGIN)])  # --env.type=bimanual for lerobot-eval
    for cmd in steps:
        log(f"$ {' '.join(cmd)}")
        got = subprocess.run(cmd, capture_output=True, text=True)
        if got.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{got.stdout[-3000:]}{got.stderr[-3000:]}")
    STAMP.write_text(wanted)
    return python


if __name__ == "__main__":
    print(ensure(log=lambda m: print(m, file=sys.stderr)))
