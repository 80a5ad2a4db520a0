"""sweeps.records: finished runs' records copied in the same layout, nothing else."""
import json

import numpy as np
import pytest

from sweeps import records


def test_records_are_copied_in_the_runs_layout(tmp_path):
    runs, dest = tmp_path / "runs", tmp_path / "results"
    done = runs / "bc" / "zero_noise" / "cpu" / "demos200_seed0"
    busy = runs / "bc" / "zero_noise" / "cpu" / "demos200_seed1"
    for d in (done, busy):
        d.mkdir(parents=True)
        (d / "config.yaml").write_text("seed: 0\n")
        (d / "checkpoint.pt").write_bytes(b"weights")
        np.savez(d / "best_rollouts.npz", observation=np.arange(6.0).reshape(2, 3), step=5)
    (done / "results.json").write_text(json.dumps({"best": {"return_mean": 1.0}}))
    records.main([str(runs), str(dest)])
    out = dest / "bc" / "zero_noise" / "cpu" / "demos200_seed0"
    assert sorted(p.name for p in out.iterdir()) == ["best_rollouts.npz", "config.yaml", "results.json"]
    with np.load(out / "best_rollouts.npz") as data:
        assert np.array_equal(data["observation"], np.arange(6.0).reshape(2, 3)) and data["step"] == 5
    assert not (dest / "bc" / "zero_noise" / "cpu" / "demos200_seed1").exists()  # unfinished
    assert not records.copy_record(done, out)  # unchanged: nothing rewritten


def small_policy(folder, hidden):
    import torch

    from algorithms.common import policy_file
    from algorithms.config import algo_config
    from bimanual.task import ACT_DIM, OBS_DIM

    algo = policy_file.build_acting(algo_config("bc", "smoke", hidden=hidden), OBS_DIM, ACT_DIM,
                                    torch.device("cpu"))
    policy_file.save_policy(folder / "policy", algo, {"returns": []}, [])
    return (folder / "policy" / "model.safetensors").read_bytes()


def test_records_ship_a_small_policy_and_leave_a_large_one(tmp_path, monkeypatch):
    runs, dest = tmp_path / "runs", tmp_path / "results"
    small, large = runs / "bc" / "s", runs / "diffusion" / "l"
    for d, hidden in ((small, [4]), (large, [64, 64])):
        d.mkdir(parents=True)
        (d / "config.yaml").write_text("seed: 0\n")
        (d / "results.json").write_text("{}")
        small_policy(d, hidden)
        (d / "checkpoint.pt").write_bytes(b"resumable")
    monkeypatch.setattr(records, "POLICY_MAX_BYTES", 10_000)
    records.main([str(runs), str(dest)])
    shipped = dest / "bc" / "s" / "policy" / "model.safetensors"
    assert shipped.read_bytes() == (small / "policy" / "model.safetensors").read_bytes()
    assert not (dest / "diffusion" / "l" / "policy").exists()
    assert not (dest / "bc" / "s" / "checkpoint.pt").exists()
    new = small_policy(small, [5])  # a changed policy replaces the shipped one
    assert records.copy_record(small, dest / "bc" / "s")
    assert shipped.read_bytes() == new


def test_a_record_that_does_not_read_is_skipped_and_nothing_of_it_copied(tmp_path, capsys):
    runs, dest = tmp_path / "runs", tmp_path / "results"
    good, truncated, tampered = runs / "good", runs / "truncated", runs / "tampered"
    for d in (good, truncated, tampered):
        d.mkdir(parents=True)
        (d / "config.yaml").write_text("seed: 0\n")
        (d / "results.json").write_text("{}")
        np.savez(d / "best_rollouts.npz", step=1, observation=np.zeros((2, 3)))
        small_policy(d, [4])
    blob = (truncated / "best_rollouts.npz").read_bytes()
    (truncated / "best_rollouts.npz").write_bytes(blob[: len(blob) // 2])
    weights = tampered / "policy" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-4] + b"\x01\x02\x03\x04")
    with pytest.raises(SystemExit) as stop:
        records.main([str(runs), str(dest)])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "truncated/best_rollouts.npz does not read" in err and "tampered/policy" in err
    assert (dest / "good" / "policy" / "model.safetensors").exists()
    assert not (dest / "truncated").exists() and not (dest / "tampered").exists()


def test_expert_records_stand_in_for_a_missing_dataset(tmp_path, monkeypatch):
    from sweeps import runs as runs_module

    data, dest = tmp_path / "data", tmp_path / "expert"
    folder = data / "reference" / "zero_noise" / "train"
    folder.mkdir(parents=True)
    (folder / "meta.json").write_text(json.dumps({"returns": [70.0, 72.0], "summary": {"success_rate": 1.0}}))
    (folder / "summary.json").write_text("{}")
    (folder / "data").mkdir()  # the arrays stay behind, and so does the TensorDict's own meta
    (folder / "data" / "meta.json").write_text("{}")
    records.main([str(data), str(dest), "--expert"])
    assert sorted(p.name for p in (dest / "reference" / "zero_noise" / "train").iterdir()) == [
        "meta.json", "summary.json"]
    monkeypatch.setattr(runs_module, "EXPERT_RECORDS", dest)
    runs_module._meta.cache_clear()
    gone = "elsewhere/datasets/reference/zero_noise/train"  # a fresh clone: no dataset there
    assert runs_module.expert_returns(gone, 2) == [70.0, 72.0]
    assert runs_module.expert_attempted_success(gone) == 1.0
    runs_module._meta.cache_clear()
