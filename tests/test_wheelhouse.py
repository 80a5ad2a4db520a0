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


@pytest.mark.slow
def test_offline_install_of_the_algorithm_stack_beside_torch(tmp_path):
    wh, target = tmp_path / "wheelhouse", tmp_path / "site"
    got = run("download", "--out", str(wh))  # downloads the set, then checks it is complete
    assert got.returncode == 0, got.stdout + got.stderr
    assert "complete for Python" in got.stdout
    wheels = sorted(p.name for p in (wh / f"py{sys.version_info[0]}{sys.version_info[1]}").iterdir())
    assert not any(w.startswith(("torch-", "numpy-", "nvidia", "triton")) for w in wheels)
    got = run("install", "--out", str(wh), "--target", str(target))
    assert got.returncode == 0, got.stdout + got.stderr
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import torch; "
            + "; ".join(f"import {m}" for m in STACK_MODULES)
            + "; bad = [m.__name__ for m in (" + ", ".join(STACK_MODULES)
            + ") if not m.__file__.startswith(sys.argv[1])]; "
            "assert not bad, bad; assert not torch.__file__.startswith(sys.argv[1])")
    imported = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True,
                              text=True, timeout=300, env=dict(os.environ, PYTHONNOUSERSITE="1"))
    assert imported.returncode == 0, imported.stderr


def test_an_incomplete_wheelhouse_is_named(tmp_path):
    (tmp_path / f"py{sys.version_info[0]}{sys.version_info[1]}").mkdir()
    got = run("check", "--out", str(tmp_path))
    assert got.returncode != 0 and "is not a complete set" in got.stderr
    got = run("install", "--out", str(tmp_path / "none"))
    assert got.returncode != 0 and "make wheelhouse" in got.stderr
