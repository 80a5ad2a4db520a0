"""The offline install for a node with its own PyTorch: the wheelhouse for this Python,
checked complete with pip --no-index, installed into a throwaway folder, imported from it
beside this environment's torch."""
import os
import subprocess
import sys

import pytest

from helpers import ROOT

TOOL = ROOT / "tools" / "wheelhouse.py"
STACK_MODULES = ["torchrl", "tensordict", "hydra", "omegaconf", "antlr4", "diffusers", "optuna"]


def run(*args, timeout=900):
    return subprocess.run([sys.executable, str(TOOL), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def make(*args, timeout=1200):
    return subprocess.run(["make", "--no-print-directory", "-C", str(ROOT), *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow
def test_offline_install_of_the_algorithm_stack_beside_torch(tmp_path):
    """The documented commands, literally: `make wheelhouse PY=<version>` (here this Python's,
    so that its install can be imported), then `make install-offline ... TARGET=`."""
    wh, target = tmp_path / "wheelhouse", tmp_path / "site"
    version = "%d.%d" % sys.version_info[:2]
    got = make("wheelhouse", f"PY={version}", f"WHEELS={wh}")  # downloads the set, then checks it
    assert got.returncode == 0, got.stdout + got.stderr
    assert f"complete for Python {version}" in got.stdout
    wheels = sorted(p.name for p in (wh / f"py{sys.version_info[0]}{sys.version_info[1]}").iterdir())
    assert not any(w.startswith(("torch-", "numpy-", "nvidia", "triton")) for w in wheels)
    got = make("install-offline", f"PY={sys.executable}", f"WHEELS={wh}", f"TARGET={target}")
    assert got.returncode == 0, got.stdout + got.stderr
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import torch; "
            + "; ".join(f"import {m}" for m in STACK_MODULES)
            + "; bad = [m.__name__ for m in (" + ", ".join(STACK_MODULES)
            + ") if not m.__file__.startswith(sys.argv[1])]; "
            "assert not bad, bad; assert not torch.__file__.startswith(sys.argv[1])")
    imported = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True,
                              text=True, timeout=300, env=dict(os.environ, PYTHONNOUSERSITE="1"))
    assert imported.returncode == 0, imported.stderr


@pytest.mark.slow
def test_the_documented_wheelhouse_for_another_python_needs_no_venv_of_it(tmp_path):
    """`make wheelhouse PY=3.12` as docs/performance.md has it: the project's venv downloads
    and checks the set for 3.12 (no .venv-3.12 is made)."""
    got = make("wheelhouse", "PY=3.12", f"WHEELS={tmp_path}")
    assert got.returncode == 0, got.stdout + got.stderr
    assert "complete for Python 3.12" in got.stdout
    assert not (ROOT / ".venv-3.12").exists()


def test_the_node_install_makes_a_venv_that_sees_the_nodes_torch():
    got = make("-n", "install-offline", "PY=python3")
    assert got.returncode == 0, got.stderr
    assert got.stdout.splitlines() == [
        "python3 -m venv --system-site-packages .venv-python3",
        ".venv-python3/bin/python tools/wheelhouse.py install --out wheelhouse",
        "touch .venv-python3/.installed"]
    gpu = make("-n", "gpu-check", "PY=python3")
    assert ".venv-python3/bin/python -m algorithms.gpu_check" in gpu.stdout


def test_the_gpu_check_needs_no_simulator():
    code = "import sys, algorithms.gpu_check; print(sorted({'mujoco', 'dm_control'} & set(sys.modules)))"
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         timeout=300)
    assert got.returncode == 0 and got.stdout.strip() == "[]", got.stderr


def test_an_incomplete_wheelhouse_is_named(tmp_path):
    (tmp_path / f"py{sys.version_info[0]}{sys.version_info[1]}").mkdir()
    got = run("check", "--out", str(tmp_path))
    assert got.returncode != 0 and "is not a complete set" in got.stderr
    got = run("install", "--out", str(tmp_path / "none"))
    assert got.returncode != 0 and "make wheelhouse" in got.stderr
