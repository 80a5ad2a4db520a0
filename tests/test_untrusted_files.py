"""Checkpoints and policy files are data: loading one that holds code runs nothing.

A file made to run code when unpickled (here: it would create a marker folder) is given to
every loader of checkpoints and policies; each refuses it with one line naming the file, and
the marker never appears.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
import torch

from algorithms.common import checkpoint
from helpers import ROOT, copy_smoke_data, train


class Payload:
    """Unpickling this calls os.mkdir(marker)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return os.mkdir, (self.marker,)


def test_the_payload_would_run_if_unpickled(tmp_path):
    """The control: loaded the unsafe way, the file does create its marker."""
    marker, path = tmp_path / "marker", tmp_path / "evil.pt"
    torch.save({"evaluations": [Payload(marker)]}, path)
    torch.load(path, weights_only=False)
    assert marker.is_dir()


def test_checkpoint_load_refuses_code(tmp_path):
    marker, path = tmp_path / "marker", tmp_path / "checkpoint.pt"
    torch.save({"algo": {}, "evaluations": [Payload(marker)]}, path)
    with pytest.raises(checkpoint.CheckpointError, match="holds more than data"):
        checkpoint.load(path)
    assert not marker.exists()


def test_checkpoints_round_trip_as_data(tmp_path):
    """The RNG states a checkpoint holds are plain data and restore the generators."""
    import numpy as np

    state = checkpoint.rng_state()
    checkpoint.save({"rng": state}, tmp_path / "c.pt")
    draws = np.random.rand(3), torch.rand(3)
    checkpoint.set_rng_state(checkpoint.load(tmp_path / "c.pt")["rng"])
    assert (np.random.rand(3) == draws[0]).all() and torch.equal(torch.rand(3), draws[1])


@pytest.fixture(scope="module")
def run(smoke_data, tmp_path_factory):
    data = copy_smoke_data(smoke_data, tmp_path_factory.mktemp("smoke-data"))
    run_dir = tmp_path_factory.mktemp("run") / "run"
    r = train(["algo=bc", f"hydra.run.dir={run_dir}"], data)
    assert r.returncode == 0, r.stderr
    return data, run_dir


@pytest.mark.slow
@pytest.mark.parametrize("file", ["best.pt", "checkpoint.pt"])
def test_entry_points_refuse_code_in_a_run(file, run, tmp_path):
    data, original = run
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    marker = tmp_path / "marker"
    state = checkpoint.load(run_dir / file)
    state["evaluation" if file == "best.pt" else "evaluations"] = Payload(marker)
    torch.save(state, run_dir / file)
    env = dict(os.environ, WANDB_MODE="disabled")
    commands = [[sys.executable, str(ROOT / "evaluate.py"), f"run={run_dir}",
                 f"ckpt={'best' if file == 'best.pt' else 'last'}", "rollouts=1"]]
    if file == "best.pt":
        commands.append([sys.executable, str(ROOT / "video.py"), f"run={run_dir}",
                         f"out={tmp_path}/v.mp4", "max_steps=5"])
    for cmd in commands:
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode != 0 and "holds more than data" in out.stderr, out.stderr[-2000:]
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr  # one line, no traceback
    if file == "checkpoint.pt":  # a resume reads it too
        (run_dir / "results.json").unlink()
        out = train(["algo=bc", f"hydra.run.dir={run_dir}"], data)
        assert out.returncode == 2 and "holds more than data" in out.stderr, out.stderr[-2000:]
    assert not marker.exists()
