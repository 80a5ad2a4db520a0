"""Concurrent jobs on missing data: one generates under a lock, the others wait and load;
a dead holder never blocks; a live one is waited on with a timeout that names the lock."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from bimanual.config import load_env_config
from bimanual.dataset import DatasetError, dataset_dir, generation_lock, load_dataset
from bimanual.demos import ensure_dataset

pytestmark = pytest.mark.slow  # every test here starts Python subprocesses

ROOT = Path(__file__).resolve().parents[1]
ENSURE = """
import json, sys
from bimanual.config import load_env_config
from bimanual.dataset import dataset_dir, load_dataset
from bimanual.demos import ensure_dataset
cfg = load_env_config("zero_noise")
made = ensure_dataset(cfg, "train", 1, sys.argv[1], sys.argv[2], workers=1, progress=False,
                      lock_timeout_s=float(sys.argv[3]))
seen = load_dataset(dataset_dir(sys.argv[1], cfg.name, "train", cfg.scene.variant)).identity()
print(json.dumps({"generated": made, "checksum": seen["checksum"]}))
"""
HOLD = """
import sys, time
from bimanual.dataset import generation_lock
with generation_lock(sys.argv[1], 5):
    print("held", flush=True)
    time.sleep(60)
"""


def _python(code, *args, wait=True):
    env = dict(os.environ, MUJOCO_GL="egl")
    cmd = [sys.executable, "-c", code, *map(str, args)]
    if wait:
        return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_two_processes_on_one_missing_dataset_both_succeed_with_identical_data(tmp_path):
    root, orig = tmp_path / "ds", tmp_path / "orig"
    procs = [_python(ENSURE, root, orig, 300, wait=False) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    said = [json.loads(o.strip().splitlines()[-1]) for o, _ in outs]
    assert sorted(s["generated"] for s in said) == [False, True]  # one generated, one waited
    # both loaded the same files, and those are what one process alone makes
    alone = tmp_path / "alone"
    ensure_dataset(load_env_config("zero_noise"), "train", 1, alone, tmp_path / "orig_alone",
                   workers=1, progress=False)
    folder = dataset_dir(root, "zero_noise", "train", "reference")
    by_itself = load_dataset(dataset_dir(alone, "zero_noise", "train", "reference"))
    assert said[0]["checksum"] == said[1]["checksum"] == by_itself.identity()["checksum"]
    assert torch.equal(load_dataset(folder).data["action"], by_itself.data["action"])
    assert not list(folder.parent.glob(".train.parts-*"))  # no leftovers
    assert (orig / json.loads((folder / "meta.json").read_text())["demo_fingerprint"]
            / "train.npz").exists()


def test_a_live_holder_times_out_with_a_message_naming_the_lock(tmp_path):
    folder = dataset_dir(tmp_path / "ds", "zero_noise", "train", "reference")
    holder = _python(HOLD, folder, wait=False)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(DatasetError, match=r"\.train\.lock"):
            ensure_dataset(load_env_config("zero_noise"), "train", 1, tmp_path / "ds",
                           tmp_path / "orig", workers=1, progress=False, lock_timeout_s=0.5)
        assert not folder.exists()  # nothing half-made
    finally:
        holder.kill()
        holder.wait()


def test_a_killed_holder_never_blocks(tmp_path):
    folder = dataset_dir(tmp_path / "ds", "zero_noise", "train", "reference")
    holder = _python(HOLD, folder, wait=False)
    assert holder.stdout.readline().strip() == "held"
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert (folder.parent / ".train.lock").exists()  # the file stays; the OS lock is gone
    t0 = time.perf_counter()
    with generation_lock(folder, 2) as held:
        assert held.lock.is_locked  # acquired at once, not after a timeout
        waited = time.perf_counter() - t0
    assert waited < 1.0 and not held.lock.is_locked


def test_a_generation_killed_midway_leaves_no_dataset(tmp_path):
    root, orig = tmp_path / "ds", tmp_path / "orig"
    code = ENSURE.replace('"train", 1,', '"train", 3,')
    proc = _python(code, root, orig, 300, wait=False)
    parts = dataset_dir(root, "zero_noise", "train", "reference").parent
    deadline = time.time() + 120
    while not list(parts.glob(".train.parts-*/episode_*.npz")) and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    folder = dataset_dir(root, "zero_noise", "train", "reference")
    assert not (folder / "meta.json").exists()
    with pytest.raises(DatasetError, match="no dataset"):
        load_dataset(folder)


def test_a_second_train_py_on_a_busy_run_folder_stops_and_touches_nothing(tmp_path):
    from algorithms.common.run_settings import run_folder_busy, run_folder_lock

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "train.log").write_text("the first process's log\n")  # as Hydra leaves it
    with run_folder_lock(run_dir):
        r = subprocess.run([sys.executable, "train.py", "experiment=smoke", f"hydra.run.dir={run_dir}"],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "is in use by another train.py" in r.stderr and "hydra.run.dir" in r.stderr
    assert (run_dir / "train.log").read_text().startswith("the first process's log")
    assert sorted(p.name for p in run_dir.iterdir()) == [".train.lock", "train.log"]  # nothing else written, nothing removed
    assert not run_folder_busy(run_dir)  # released with its holder: the next one gets it at once
