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
