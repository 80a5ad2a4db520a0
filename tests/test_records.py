"""sweeps.records: finished runs' records copied in the same layout, nothing else."""
import json

import numpy as np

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


def test_records_ship_a_small_policy_and_leave_a_large_one(tmp_path, monkeypatch):
    runs, dest = tmp_path / "runs", tmp_path / "results"
    small, large = runs / "bc" / "s", runs / "diffusion" / "l"
    for d, size in ((small, 1000), (large, 4000)):
        d.mkdir(parents=True)
        (d / "config.yaml").write_text("seed: 0\n")
        (d / "results.json").write_text("{}")
        (d / "best.pt").write_bytes(b"w" * size)
        (d / "checkpoint.pt").write_bytes(b"resumable")
    monkeypatch.setattr(records, "POLICY_MAX_BYTES", 2000)
    records.main([str(runs), str(dest)])
    assert (dest / "bc" / "s" / "best.pt").read_bytes() == b"w" * 1000
    assert not (dest / "diffusion" / "l" / "best.pt").exists()
    assert not (dest / "bc" / "s" / "checkpoint.pt").exists()
    (small / "best.pt").write_bytes(b"v" * 1000)  # a changed policy replaces the shipped one
    assert records.copy_record(small, dest / "bc" / "s")
    assert (dest / "bc" / "s" / "best.pt").read_bytes() == b"v" * 1000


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
