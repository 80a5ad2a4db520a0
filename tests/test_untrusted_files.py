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
def test_entry_points_refuse_code_in_a_checkpoint(run, tmp_path):
    data, original = run
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    marker = tmp_path / "marker"
    state = checkpoint.load(run_dir / "checkpoint.pt")
    state["evaluations"] = Payload(marker)
    torch.save(state, run_dir / "checkpoint.pt")
    env = dict(os.environ, WANDB_MODE="disabled")
    cmd = [sys.executable, str(ROOT / "evaluate.py"), f"run={run_dir}", "ckpt=last", "rollouts=1"]
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "holds more than data" in out.stderr, out.stderr[-2000:]
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr  # one line, no traceback
    (run_dir / "results.json").unlink()  # a resume reads it too
    out = train(["algo=bc", f"hydra.run.dir={run_dir}"], data)
    assert out.returncode == 2 and "holds more than data" in out.stderr, out.stderr[-2000:]
    assert not marker.exists()


@pytest.mark.slow
def test_a_policy_in_the_old_pickle_format_is_converted_as_data_or_refused(run, tmp_path):
    """A run folder holding a `best.pt` (the policy format before policy folders): evaluate.py
    and video.py point to the conversion, which reads it as data only; one holding code is
    refused by it and by a resume."""
    data, original = run
    run_dir = tmp_path / "run"
    shutil.copytree(original, run_dir)
    from algorithms.common import policy_file

    policy = policy_file.load_policy(run_dir / "policy", torch.device("cpu"))[0]
    good = {"algorithm": "bc", "acting": policy.acting_state_dict(),
            "evaluation": policy_file.read_config(run_dir / "policy")["evaluation"], "code": []}
    shutil.rmtree(run_dir / "policy")
    marker = tmp_path / "marker"
    torch.save({**good, "evaluation": Payload(marker)}, run_dir / "best.pt")
    env = dict(os.environ, WANDB_MODE="disabled")
    for cmd in ([sys.executable, str(ROOT / "evaluate.py"), f"run={run_dir}", "rollouts=1"],
                [sys.executable, str(ROOT / "video.py"), f"run={run_dir}", "max_steps=5"]):
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 2 and "sweeps.records --convert" in out.stderr, out.stderr[-2000:]
    convert = [sys.executable, "-m", "sweeps.records", "--convert", str(run_dir)]
    out = subprocess.run(convert, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and "holds more than data" in out.stderr, out.stderr[-2000:]
    (run_dir / "results.json").unlink()  # an unfinished run with such a file: not resumed
    out = train(["algo=bc", f"hydra.run.dir={run_dir}"], data)
    assert out.returncode == 2 and "holds more than data" in out.stderr, out.stderr[-2000:]
    assert not marker.exists() and not (run_dir / "policy").exists()
    torch.save(good, run_dir / "best.pt")  # the same file holding data only: converted
    out = subprocess.run(convert, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert policy_file.is_policy_folder(run_dir / "policy") and not (run_dir / "best.pt").exists()
