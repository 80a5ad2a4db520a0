"""What the train.py end-to-end tests share: a module's copy of the smoke data, the same
after one warm-up run, the checks every finished smoke run must pass, and evaluate.py."""
import json
import os
import sys
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bimanual import provenance
from helpers import ROOT, copy_smoke_data, train


@pytest.fixture(scope="module")
def data(smoke_data, tmp_path_factory):
    return copy_smoke_data(smoke_data, tmp_path_factory.mktemp("smoke-data"))


@pytest.fixture(scope="module")
def warm(data, tmp_path_factory):
    """The smoke dataset exists, so later failures are about the request, not the data."""
    r = train(["algo=bc", f"hydra.run.dir={tmp_path_factory.mktemp('warm')}/run"], data)
    assert r.returncode == 0, r.stdout + r.stderr
    return data


def same_code(recorded: list[dict], here: dict) -> bool:
    """A record made by this checkout in one stretch: the same commit, edits, libraries and
    seed scheme, the same numerics mode and CPU (thread counts and the pin's state are the
    run's own, not this test process's)."""
    keys = ("commit", "dirty", "packages", "seed_scheme")
    numerics = lambda v: {k: v["numerics"].get(k) for k in ("mode", "cpu")}  # noqa: E731
    return (len(recorded) == 1 and all(recorded[0][k] == here[k] for k in keys)
            and numerics(recorded[0]) == numerics(here))


def check_results(run_dir: Path, algo: str, n_evals: int = 2):
    res = json.loads((run_dir / "results.json").read_text())
    assert res["algorithm"] == algo and res["env"] == "zero_noise" and res["demos"] == 2
    assert len(res["evaluations"]) == n_evals
    assert res["budget"] == "smoke" and res["eval_starts"] == "train"
    assert res["device"] == "cpu" or res["device"].startswith("cuda")
    gaussian, collects = algo in ("bc", "dagger", "gail"), algo in ("dagger", "gail")
    for e in res["evaluations"]:
        assert set(e) == {"step", "return_mean", "return_se", "success_rate", "env_steps", "wall_s",
                          "train_wall_s", "unstable_episodes", "invalid_rotations", "singular_steps",
                          "training", "validation", "device", "action_change"} | (
            {"mode", "other_mode"} if gaussian else set()) | ({"collection"} if collects else set())
        if gaussian:  # the other action mode, on the same starts: its own numbers per rollout
            om = e["other_mode"]
            assert {e["mode"], om["mode"]} == {"mean", "sample"}
            assert len(om["returns"]) == res["rollouts"] and 0 <= om["success_rate"] <= 1
        if collects:  # the training collections' true outcome since the last evaluation
            c = e["collection"]
            assert c["iterations"] >= 1 and 0 <= c["true_success_rate"] <= 1
            assert 0 < c["true_length_mean"] <= 100  # the smoke's train_horizon
        assert e["training"] and all(isinstance(v, float) for v in e["training"].values())
        assert e["device"]["type"] == res["device"].split(":")[0]  # what computed it
        v = e["validation"]  # held-out errors beside the mean-action baseline's, same units
        for key in ("pos_err", "rot_err", "loss"):
            assert np.isfinite(v[f"val/{key}"]) and np.isfinite(v[f"val/baseline_{key}"]), key
        assert v["val/pos_err"] >= 0 and 0 <= v["val/rot_err"] <= np.pi
        assert 0.0 <= e["success_rate"] <= 1.0 and e["env_steps"] > 0
        assert 0 < e["train_wall_s"] <= res["train_wall_s"]
        assert 0 <= e["unstable_episodes"] <= res["rollouts"]
        assert e["action_change"] >= 0  # the mean step-to-step change of the velocity command
    assert res["best"]["return_mean"] == max(e["return_mean"] for e in res["evaluations"])
    assert res["train_wall_s"] > 0
    assert res["demos_action_change"] > 0  # the same measure on the demos the run learned from
    walls = [e["train_wall_s"] for e in res["evaluations"]]
    assert walls == sorted(walls) and walls[-1] == res["train_wall_s"]
    assert res["experiment"] == "smoke" and res["sensitivity"] is None and res["study"] is None
    assert res["scene"] == "reference"  # the default scene
    identity = res["dataset_identity"]  # the data it was trained on, to the byte
    assert identity["scene"] == "reference" and len(identity["checksum"]) == 64
    assert identity["fingerprint"] and identity["episodes"] >= res["demos"]
    assert (run_dir / "checkpoint.pt").exists() and (run_dir / "best_rollouts.npz").exists()
    assert (run_dir / "policy" / "model.safetensors").exists() and (run_dir / "policy" / "config.json").exists()
    starts = json.loads((run_dir / "starts.json").read_text())  # the evaluation starts, by seed
    assert len(starts["demo_seeds"]) == len(starts["checksums"]) >= 1 and starts["split"] == "train"
    assert (run_dir / "config.yaml").exists() and list((run_dir / "logs").rglob("*.csv"))
    assert same_code(res["code"], provenance.code_version())  # the code and libraries that made it
    assert res["code"][0]["numerics"]["pinned"] is True  # pinned CPU numerics, read back
    if collects:  # every iteration's truth, one entry per logged step
        steps = res["collection"]["step"]
        assert steps == sorted(steps) and len(res["collection"]["collect/true_return_mean"]) == len(steps)
    else:
        assert res["collection"] is None
    assert res["numerics"]["precision"] == "32" and res["numerics"]["deterministic_algorithms"]
    return res


def evaluate(args, timeout=300):
    cmd = [sys.executable, str(ROOT / "evaluate.py"), *args]
    env = dict(os.environ, WANDB_MODE="disabled", MUJOCO_GL="egl")
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
