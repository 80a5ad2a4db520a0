"""Datasets: generation (resumable, deterministic), validation, corruption, import."""
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from bimanual.config import load_env_config
from bimanual.dataset import DatasetError, load_dataset
from bimanual.course import OriginalDemo, load_demos, save_demos
from bimanual.demos import (_work, _worker_init, build_dataset, config_fingerprint, demo_seed,
                            episode_seed)
from bimanual.expert import WaypointExpert
from bimanual.sim import Simulation


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    return tmp_path_factory.mktemp("originals")


@pytest.fixture(scope="module")
def built(tmp_path_factory, originals):
    cfg = load_env_config("low_noise")
    root = tmp_path_factory.mktemp("datasets")
    summary = build_dataset(cfg, "train", 2, root, originals, seed=0, workers=1, progress=False)
    return cfg, root, summary


@pytest.mark.slow
def test_dataset_layout_and_alignment(built):
    cfg, root, summary = built
    assert summary["success_rate"] == 1.0 and summary["episodes"] == 2
    ds = load_dataset(root / "reference" / "low_noise" / "train", expect_fingerprint=config_fingerprint(cfg, True))
    td = ds.data
    for key in ("observation", "action", "episode", ("next", "observation"), ("next", "reward"),
                ("next", "done")):
        assert key in td.keys(include_nested=True)
    assert td["observation"].shape[1] == 36 and td["action"].shape[1] == 18
    assert set(td["episode"].unique().tolist()) == {0, 1}
    for sl in ds.episode_slices():
        obs, nxt = td["observation"][sl], td["next", "observation"][sl]
        assert torch.equal(nxt[:-1], obs[1:])  # (o_t, a_t) -> o_{t+1}
        assert bool(td["next", "done"][sl][-1]) and not td["next", "done"][sl][:-1].any()
    meta = ds.meta
    assert meta["code_version"] and meta["demo_seeds"] == [demo_seed(0, "train", i) for i in (0, 1)]
    assert json.loads((root / "reference" / "low_noise" / "train" / "summary.json").read_text())["episodes"] == 2


@pytest.mark.slow
def test_first_n_episodes_and_too_many(built):
    _, root, _ = built
    one = load_dataset(root / "reference" / "low_noise" / "train", n_episodes=1)
    assert one.n_episodes == 1 and set(one.data["episode"].tolist()) == {0}
    with pytest.raises(DatasetError, match="holds 2"):
        load_dataset(root / "reference" / "low_noise" / "train", n_episodes=3)


@pytest.mark.slow
def test_wrong_config_and_missing_dataset(built, tmp_path):
    _, root, _ = built
    with pytest.raises(DatasetError, match="another scene/controller/task/expert config"):
        load_dataset(root / "reference" / "low_noise" / "train",
                     expect_fingerprint=config_fingerprint(load_env_config("high_noise"), True))
    with pytest.raises(DatasetError, match="no dataset"):
        load_dataset(tmp_path / "nothing")


@pytest.mark.slow
def test_existing_dataset_is_never_overwritten(built, originals):
    cfg, root, _ = built
    before = (root / "reference" / "low_noise" / "train" / "meta.json").read_text()
    with pytest.raises(DatasetError, match="already exists"):
        build_dataset(cfg, "train", 2, root, originals, workers=1, progress=False)
    assert (root / "reference" / "low_noise" / "train" / "meta.json").read_text() == before


@pytest.mark.slow
def test_corruption_is_detected(built, tmp_path):
    import shutil
    _, root, _ = built
    copy = tmp_path / "copy"
    shutil.copytree(root / "reference" / "low_noise" / "train", copy)
    target = next(p for p in (copy / "data").rglob("*.memmap"))
    raw = bytearray(target.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    target.write_bytes(bytes(raw))
    with pytest.raises(DatasetError, match="corrupt"):
        load_dataset(copy)
    (copy / "meta.json").write_text("{not json")
    with pytest.raises(DatasetError, match="corrupt"):
        load_dataset(copy)


def test_edited_metadata_is_detected_and_changes_the_identity(built, tmp_path):
    """An edited meta.json (an episode's length: another training set) is refused like an
    edited array file; the identity covers the metadata, not where or by what it was made."""
    import json
    import shutil
    _, root, _ = built
    copy = tmp_path / "copy"
    shutil.copytree(root / "reference" / "low_noise" / "train", copy)
    meta = json.loads((copy / "meta.json").read_text())
    before = load_dataset(copy).identity()
    assert meta["meta_checksum"] and before["checksum"]
    meta.update(code_version="elsewhere", numerics={"cpu": "another"})  # provenance only
    (copy / "meta.json").write_text(json.dumps(meta))
    assert load_dataset(copy).identity() == before
    meta["lengths"][0] -= 1
    (copy / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="meta.json was edited"):
        load_dataset(copy)
    meta["meta_checksum"] = __import__("bimanual.dataset").dataset.meta_checksum(meta)
    (copy / "meta.json").write_text(json.dumps(meta))  # re-signed: loads, as other data
    assert load_dataset(copy, verify=False).identity()["checksum"] != before["checksum"]


@pytest.mark.slow
def test_generation_is_deterministic_and_resumable(built, originals, tmp_path):
    cfg, root, _ = built
    ref = load_dataset(root / "reference" / "low_noise" / "train").data
    # a "killed" run: episode 0 finished as a part, then the same command starts again
    _worker_init(cfg)
    parts = tmp_path / "reference" / "low_noise" / f".train.parts-{config_fingerprint(cfg, True)}"
    parts.mkdir(parents=True)
    demo_dir = originals / config_fingerprint(cfg) / "train"
    _work(dict(index=0, demo_seed=demo_seed(0, "train", 0), imported=None,
               episode_seed=episode_seed(0, "train", 0, cfg.name),
               demo_path=str(demo_dir / "demo_00000.npz"),
               episode_path=str(parts / "episode_00000.npz")))
    summary = build_dataset(cfg, "train", 2, tmp_path, originals, seed=0, workers=1, progress=False)
    assert summary["resumed_episodes"] == 1
    again = load_dataset(tmp_path / "reference" / "low_noise" / "train").data
    assert torch.equal(ref["observation"], again["observation"])
    assert torch.equal(ref["action"], again["action"])


@pytest.mark.slow
def test_original_demo_is_a_function_of_its_seed(cfg):
    a = WaypointExpert(Simulation(cfg.scene), cfg).original_demo(5)
    b = WaypointExpert(Simulation(cfg.scene), cfg).original_demo(5)
    assert np.array_equal(a.course, b.course) and np.array_equal(a.grasp_state, b.grasp_state)


def test_import_round_trip(demos, tmp_path, cfg):
    path = tmp_path / "demos.npz"
    save_demos(demos, path)
    back = load_demos(path)
    for x, y in zip(demos, back):
        assert np.array_equal(x.course, y.course) and np.array_equal(x.grasp_state, y.grasp_state)
        assert x.seed == y.seed and x.lift_height == y.lift_height
    # a course recorded elsewhere: no grasp state; ours is made by picking up from its start
    external = tmp_path / "external.npz"
    np.savez(external, courses=demos[0].course, lengths=[len(demos[0].course)],
             start_pos=[demos[0].start_pos], start_quat=[demos[0].start_quat],
             lift_height=[demos[0].lift_height])
    (imp,) = load_demos(external)
    assert imp.grasp_state is None
    done = WaypointExpert(Simulation(cfg.scene), cfg).complete(imp)
    assert np.array_equal(done.course, demos[0].course) and done.grasp_state is not None


def test_bad_original_demo_files(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, courses=np.zeros((5, 13)), lengths=[5], start_pos=[[0, 0, 0]],
             start_quat=[[1, 0, 0, 0]], lift_height=[0.3])
    with pytest.raises(ValueError, match="course must be"):
        load_demos(bad)
    missing = tmp_path / "missing.npz"
    np.savez(missing, courses=np.zeros((5, 14)))
    with pytest.raises(ValueError, match="lacks"):
        load_demos(missing)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable"):
        load_demos(tmp_path / "junk.npz")
    with pytest.raises(FileNotFoundError):
        load_demos(tmp_path / "nope.npz")
    with pytest.raises(ValueError):
        OriginalDemo(0, np.full((5, 14), np.nan), np.zeros(3), np.zeros(4), 0.3)


def test_generation_gives_up_after_its_attempts_and_leaves_no_dataset(tmp_path, monkeypatch):
    """An expert that keeps failing stops at `max_attempts` (10 n + 100 when unset) with an
    error naming the setting, and no dataset folder is left behind."""
    import bimanual.demos as demos

    tried = []
    monkeypatch.setattr(demos, "_worker_init", lambda cfg: None)
    monkeypatch.setattr(demos, "_work", lambda job: tried.append(job["index"]) or dict(
        index=job["index"], success=False, unstable=False, length=0, **{"return": 0.0}))
    cfg = load_env_config("zero_noise")
    with pytest.raises(DatasetError, match=r"only 0 of 2 expert episodes succeeded in 5 "
                                           r"attempts.*max_attempts=<n>"):
        build_dataset(cfg, "train", 2, tmp_path / "ds", tmp_path / "o", workers=1,
                      progress=False, max_attempts=5)
    assert tried == [0, 1, 2, 3, 4]
    tried.clear()
    with pytest.raises(DatasetError, match="in 120 attempts"):
        build_dataset(cfg, "train", 2, tmp_path / "ds", tmp_path / "o", workers=1, progress=False)
    assert len(tried) == 120
    assert not (tmp_path / "ds" / "reference" / "zero_noise" / "train").exists()


def test_pipeline_re_exports_the_record():
    """`bimanual.course` holds the record and its I/O; the pipeline hands the same objects on."""
    import bimanual.course
    import bimanual.demos

    for name in ("OriginalDemo", "load_demos", "save_demos"):
        assert getattr(bimanual.demos, name) is getattr(bimanual.course, name)


@pytest.mark.slow
@pytest.mark.parametrize("args,msg", [
    (["env=medium", "n=2"], "unknown env"),
    (["n=0"], "n must be >= 1"),
    (["n=2", "max_attempts=1"], "max_attempts=1 must be an integer >= the 2 episodes"),
])
def test_cli_bad_input_exits_nonzero(args, msg, tmp_path):
    r = subprocess.run([sys.executable, "-m", "bimanual.demos", *args, f"root={tmp_path}",
                        f"originals={tmp_path}/o", "workers=1", "progress=false"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and msg in (r.stderr + r.stdout)
