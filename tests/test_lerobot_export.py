"""Export to LeRobot's v3.0 layout and import back: the layout and schema of a copy written by
LeRobot itself, exact values both ways, the dataset card, refusals that leave nothing behind,
and (slow) export -> import -> train."""
import dataclasses
import json
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from bimanual import dataset, lerobot  # noqa: E402
from bimanual.config import load_env_config  # noqa: E402
from bimanual.course import OriginalDemo, load_demos, save_demos  # noqa: E402
from bimanual.dataset import code_version, dataset_dir, load_dataset, write_dataset  # noqa: E402
from bimanual.demos import config_fingerprint  # noqa: E402
from bimanual.export import export, main  # noqa: E402
from helpers import ROOT  # noqa: E402
from interop.layout import OURS_ONLY, layout  # noqa: E402

REFERENCE = ROOT / "tests" / "data" / "lerobot_v3_reference"  # tests/interop/make_reference.py
LENGTHS = (7, 5, 4)


def fake_demo(seed: int) -> OriginalDemo:
    return OriginalDemo(seed=seed, course=np.full((6, 14), float(seed)), start_pos=np.zeros(3),
                        start_quat=np.array([1.0, 0, 0, 0]), lift_height=0.3,
                        grasp_state=np.arange(10.0) + seed)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """A small zero_noise dataset written by the dataset writer (random values, the real
    config and fingerprints) and its original demos: (datasets root, originals root)."""
    tmp = tmp_path_factory.mktemp("data")
    cfg = load_env_config("zero_noise")
    rng = np.random.default_rng(0)
    episodes = []
    for n in LENGTHS:
        obs = rng.normal(size=(n + 1, 36)).astype(np.float32)
        term = np.zeros(n, dtype=bool)
        term[-1] = True
        episodes.append(dict(observation=obs[:-1], next_observation=obs[1:],
                             action=rng.normal(size=(n, 18)).astype(np.float32),
                             reward=rng.normal(size=n).astype(np.float32), terminated=term,
                             truncated=np.zeros(n, dtype=bool)))
    meta = {"env": "zero_noise", "scene": "reference", "split": "train",
            "fingerprint": config_fingerprint(cfg, with_noise=True),
            "demo_fingerprint": config_fingerprint(cfg), "config": dataclasses.asdict(cfg),
            "seed": 0, "demo_seeds": [10, 11, 12], "episode_indices": [0, 1, 3],
            "imported": False, "lengths": list(LENGTHS),
            "returns": [float(e["reward"].sum()) for e in episodes], "code_version": code_version()}
    write_dataset(dataset_dir(tmp / "ds", "zero_noise", "train", "reference"), episodes, meta)
    save_demos([fake_demo(s) for s in (10, 11, 12)],
               tmp / "orig" / meta["demo_fingerprint"] / "train.npz")
    return tmp / "ds", tmp / "orig"


def exported(data, out, **kw):
    root, originals = data
    return export("zero_noise", out, "lerobot", root=root, originals=originals, **kw)


def test_layout_and_schema_match_a_copy_written_by_lerobot(data, tmp_path):
    assert (REFERENCE / "meta" / "info.json").exists(), (
        f"{REFERENCE} is missing: it is committed test data, but `data/` in .gitignore hides "
        f"it unless .gitignore re-includes it (!/tests/data/ and !/tests/data/**/data/)")
    ours = layout(exported(data, tmp_path / "out"))
    ref = layout(REFERENCE)
    for part in ("files", "info", "info_keys", "data", "tasks", "episodes", "stats"):
        assert ours[part] == ref[part], part
    assert ours["row_groups_are_episodes"] and ref["row_groups_are_episodes"]
    assert ours["data"]["columns"][:5] == [
        ("observation.state", "fixed_size_list<element: float>[30]"),
        ("observation.environment_state", "fixed_size_list<element: float>[6]"),
        ("action", "fixed_size_list<element: float>[18]"), ("next.reward", "float"),
        ("next.done", "bool")]
    files = {str(p.relative_to(tmp_path / "out")) for p in (tmp_path / "out").rglob("*")
             if p.is_file()}
    assert files - set(ours["files"]) == OURS_ONLY


def pq_column(folder, key) -> np.ndarray:
    import pyarrow.parquet as pq

    col = pq.read_table(str(folder / "data/chunk-000/file-000.parquet"), columns=[key]).column(0)
    return np.stack(col.to_pylist()).astype(np.float32)


def test_an_export_from_before_the_split_still_imports(data, tmp_path):
    """Exports made before observation.environment_state held the 36 features as one
    observation.state: they are read back the same."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = exported(data, tmp_path / "out", n=2)
    read = lerobot.read_lerobot(out)
    path = out / "data/chunk-000/file-000.parquet"
    table = pq.read_table(str(path))
    whole = lerobot.join_observation(np.stack(table.column("observation.state").to_pylist()),
                                     np.stack(table.column("observation.environment_state").to_pylist()))
    old = table.drop(["observation.environment_state"]).set_column(
        0, "observation.state", pa.array(list(whole.astype(np.float32)), pa.list_(pa.float32(), 36)))
    pq.write_table(old, str(path))
    info = json.loads((out / "meta" / "info.json").read_text())
    del info["features"]["observation.environment_state"]
    info["features"]["observation.state"] = {"dtype": "float32", "shape": [36],
                                             "names": list(lerobot.OBS_NAMES)}
    (out / "meta" / "info.json").write_text(json.dumps(info))
    again = lerobot.read_lerobot(out)
    for a, b in zip(read["episodes"], again["episodes"]):
        np.testing.assert_array_equal(a["observation"], b["observation"])


def test_values_and_metadata_exactly_as_the_source(data, tmp_path):
    out = exported(data, tmp_path / "out", n=2)
    src = load_dataset(dataset_dir(data[0], "zero_noise", "train", "reference"), n_episodes=2)
    td = src.data
    read = lerobot.read_lerobot(out)
    assert [len(e["action"]) for e in read["episodes"]] == list(LENGTHS[:2])
    got = {k: np.concatenate([e[k] for e in read["episodes"]]) for k in read["episodes"][0]}
    np.testing.assert_array_equal(got["observation"], td["observation"].numpy())
    np.testing.assert_array_equal(got["action"], td["action"].numpy())
    np.testing.assert_array_equal(got["reward"], td["next", "reward"].numpy()[:, 0])
    np.testing.assert_array_equal(got["done"], td["next", "done"].numpy()[:, 0])
    assert read["tasks"] == [lerobot.TASK]
    info = read["info"]
    assert info["fps"] == 111 and info["total_episodes"] == 2 and info["total_frames"] == 12
    feats = info["features"]  # the 36 features, each once: the robot's, then the task's
    assert feats["observation.state"]["names"] == list(lerobot.STATE_NAMES)
    assert feats["observation.environment_state"]["names"] == list(lerobot.ENV_STATE_NAMES)
    assert sorted(lerobot.STATE_NAMES + lerobot.ENV_STATE_NAMES) == sorted(lerobot.OBS_NAMES)
    assert all("_peg_" in n for n in lerobot.ENV_STATE_NAMES) and len(lerobot.ENV_STATE_NAMES) == 6
    state = pq_column(out, "observation.environment_state")
    np.testing.assert_array_equal(state, td["observation"].numpy()[:, lerobot.ENV_STATE_INDEX])
    assert info["features"]["action"]["names"] == list(lerobot.ACT_NAMES)
    stats = json.loads((out / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["action"]["mean"], td["action"].numpy().mean(0), rtol=1e-6)
    assert stats["observation.state"]["count"] == [12]
    assert read["source"]["fingerprint"] == src.meta["fingerprint"]
    assert read["source"]["demo_seeds"] == [10, 11] and read["source"]["identity"] == src.identity()
    assert [d.seed for d in load_demos(out / "bimanual" / "start_demos.npz")] == [10, 11]
    import pyarrow.parquet as pq

    assert pq.ParquetFile(str(out / "data/chunk-000/file-000.parquet")).num_row_groups == 2
    ts = pq.read_table(str(out / "data/chunk-000/file-000.parquet")).column("timestamp")
    np.testing.assert_array_equal(ts.to_numpy(), (np.r_[np.arange(7), np.arange(5)] / 111)
                                  .astype(np.float32))


def test_data_files_split_past_the_size_limit(data, tmp_path, monkeypatch):
    assert lerobot._file_plan([1, 1, 1], 60 * 2**20) == [(0, 0), (0, 1), (0, 2)]  # 60 MB each
    monkeypatch.setattr(lerobot, "CHUNKS_SIZE", 2)
    assert lerobot._file_plan([1, 1, 1], 60 * 2**20) == [(0, 0), (0, 1), (1, 0)]
    monkeypatch.setattr(lerobot, "DATA_FILE_MB", 0)  # every episode in a file of its own
    out = exported(data, tmp_path / "out")
    files = sorted(str(p.relative_to(out)) for p in (out / "data").rglob("*.parquet"))
    assert files == ["data/chunk-000/file-000.parquet", "data/chunk-000/file-001.parquet",
                     "data/chunk-001/file-000.parquet"]
    import pyarrow.parquet as pq

    eps = pq.read_table(str(out / lerobot.EPISODES_PATH)).to_pydict()
    assert eps["data/chunk_index"] == [0, 0, 1] and eps["data/file_index"] == [0, 1, 0]
    assert eps["dataset_from_index"] == [0, 7, 12] and eps["dataset_to_index"] == [7, 12, 16]
    read = lerobot.read_lerobot(out)
    src = load_dataset(dataset_dir(data[0], "zero_noise", "train", "reference"))
    np.testing.assert_array_equal(np.concatenate([e["action"] for e in read["episodes"]]),
                                  src.data["action"].numpy())


def test_dataset_card(data, tmp_path):
    card = (exported(data, tmp_path / "out") / "README.md").read_text()
    license_id = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["license"]
    assert card.startswith("---\nlicense: mit\n") and license_id.lower() == lerobot.LICENSE
    for text in (lerobot.TASK, "`zero_noise`", "**Scene variant:** `reference`",
                 "9 ms (111.1 Hz)", "fps = 111", "0.1 % off", "MIT", "Episodes / frames:** 3 / 16",
                 "left_goal_rot_r00", "left_vel_z"):
        assert text in card, text


def test_names_fps_and_license():
    assert len(lerobot.OBS_NAMES) == len(set(lerobot.OBS_NAMES)) == 36
    assert len(lerobot.ACT_NAMES) == len(set(lerobot.ACT_NAMES)) == 18
    assert lerobot.OBS_NAMES[0] == "left_goal_rot_r00" and lerobot.OBS_NAMES[18] == "right_goal_rot_r00"
    assert lerobot.ACT_NAMES[6:9] == ("left_vel_x", "left_vel_y", "left_vel_z")
    cfg = dataclasses.asdict(load_env_config("high_noise"))
    assert lerobot.control_period(cfg) == pytest.approx(0.009) and lerobot.fps_of(cfg) == 111


def test_import_back_is_the_same_dataset_marked_imported(data, tmp_path):
    out = exported(data, tmp_path / "out")
    folder = lerobot.import_lerobot(out, root=tmp_path / "ds", originals=tmp_path / "orig")
    assert folder == dataset_dir(tmp_path / "ds", "zero_noise", "train", "reference")
    src = load_dataset(dataset_dir(data[0], "zero_noise", "train", "reference"))
    cfg = load_env_config("zero_noise")
    back = load_dataset(folder, expect_fingerprint=config_fingerprint(cfg, with_noise=True))
    for key in ("observation", "action", "episode", "step", ("next", "observation"),
                ("next", "reward"), ("next", "done"), ("next", "terminated"), ("next", "truncated")):
        np.testing.assert_array_equal(back.data[key].numpy(), src.data[key].numpy(), err_msg=str(key))
    meta = back.meta
    assert meta["imported"] is True and meta["lengths"] == list(LENGTHS)
    assert meta["source"]["format"] == "lerobot" and meta["source"]["exported_from"]["fingerprint"] \
        == src.meta["fingerprint"]
    assert meta["demo_seeds"] == [10, 11, 12]
    # the same bytes, recorded as imported; the identity differs only through the metadata
    # (an import's returns are summed from the stored float32 rewards; where it was imported
    # from is provenance and left out)
    assert back.meta["checksum"] == src.meta["checksum"]
    assert {k: v for k, v in back.identity().items() if k != "checksum"} == dict(
        {k: v for k, v in src.identity().items() if k != "checksum"}, imported=True)
    moved = dict(back.meta, source=dict(back.meta["source"], path="/elsewhere"))
    assert dataset.meta_checksum(moved) == back.meta["meta_checksum"]
    starts = load_demos(tmp_path / "orig" / "imported" / "train.npz")
    assert [d.seed for d in starts] == [10, 11, 12]
    np.testing.assert_array_equal(starts[2].grasp_state, fake_demo(12).grasp_state)
    with pytest.raises(lerobot.LeRobotError, match="already exists; pass --overwrite"):
        lerobot.import_lerobot(out, root=tmp_path / "ds", originals=tmp_path / "orig")
    lerobot.import_lerobot(out, root=tmp_path / "ds", originals=tmp_path / "orig", overwrite=True)
    assert load_dataset(folder).meta["n_episodes"] == 3


def test_import_of_data_from_elsewhere(data, tmp_path, monkeypatch):
    """Without our bimanual/ folder: the level must be named, the end flags come from
    next.done, the last next-observation repeats the last one, the default start states."""
    out = exported(data, tmp_path / "out")
    shutil.rmtree(out / "bimanual")
    kw = dict(root=tmp_path / "ds", originals=tmp_path / "orig", progress=False)
    with pytest.raises(lerobot.LeRobotError, match="give --env"):
        lerobot.import_lerobot(out, **kw)
    import bimanual.demos

    monkeypatch.setattr(bimanual.demos, "default_start_demos", lambda cfg, progress: [fake_demo(5)])
    back = load_dataset(lerobot.import_lerobot(out, env="zero_noise", **kw))
    src = load_dataset(dataset_dir(data[0], "zero_noise", "train", "reference"))
    np.testing.assert_array_equal(back.data["observation"].numpy(), src.data["observation"].numpy())
    nxt, obs = back.data["next", "observation"].numpy(), back.data["observation"].numpy()
    np.testing.assert_array_equal(nxt[LENGTHS[0] - 1], obs[LENGTHS[0] - 1])
    np.testing.assert_array_equal(back.data["next", "terminated"].numpy(),
                                  src.data["next", "done"].numpy())
    assert back.meta["source"]["exported_from"] is None and back.meta["demo_seeds"] == [-1] * 3
    assert [d.seed for d in load_demos(tmp_path / "orig" / "imported" / "train.npz")] == [5]


@pytest.mark.parametrize("edit, message", [
    (lambda i: i["features"]["action"].update(shape=[17]), "'action' is float32 \\[17\\]"),
    (lambda i: i["features"].pop("next.reward"), "no feature 'next.reward'"),
    (lambda i: i["features"]["observation.state"]["names"].reverse(),
     "names another layout: component 0 is 'right_torque_z'"),
    (lambda i: i.update(codebase_version="v2.1"), "format 'v2.1'; this reads 'v3.0'"),
])
def test_import_refuses_other_features(data, tmp_path, edit, message):
    out = exported(data, tmp_path / "out")
    info = json.loads((out / "meta" / "info.json").read_text())
    edit(info)
    (out / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(lerobot.LeRobotError, match=message):
        lerobot.import_lerobot(out, root=tmp_path / "ds", originals=tmp_path / "orig")
    assert not (tmp_path / "ds").exists() and not (tmp_path / "orig").exists()


def test_import_refuses_another_level(data, tmp_path):
    out = exported(data, tmp_path / "out")
    with pytest.raises(lerobot.LeRobotError, match="exported from env=zero_noise; importing it "
                                                   "as env=high_noise would mislabel it"):
        lerobot.import_lerobot(out, env="high_noise", root=tmp_path / "ds")


def test_export_refusals_leave_nothing_half_written(data, tmp_path, monkeypatch, capsys):
    root, originals = data
    args = [f"root={root}", f"originals={originals}", "format=lerobot"]
    out = tmp_path / "out"
    main(args + [f"out={out}"])
    before = (out / "meta" / "info.json").read_text()
    with pytest.raises(SystemExit, match="already exists; pass overwrite=true"):
        main(args + [f"out={out}"])
    (tmp_path / "file").write_text("x")
    with pytest.raises(SystemExit, match="is a file; format=lerobot writes a folder"):
        main(args + [f"out={tmp_path / 'file'}", "overwrite=true"])
    with pytest.raises(SystemExit, match="n=9 but .* holds 3 episodes"):
        main(args + [f"out={tmp_path / 'x'}", "n=9"])
    with pytest.raises(SystemExit, match="n must be >= 1"):
        main(args + [f"out={tmp_path / 'x'}", "n=0"])
    with pytest.raises(SystemExit, match="valid: robomimic, lerobot"):
        main(args[:2] + [f"out={tmp_path / 'x'}", "format=d4rl"])

    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(lerobot, "_card", broken)  # fails after every data file is written
    with pytest.raises(SystemExit, match="disk full"):
        main(args + [f"out={out}", "overwrite=true"])
    with pytest.raises(SystemExit, match="disk full"):
        main(args + [f"out={tmp_path / 'new'}"])
    assert (out / "meta" / "info.json").read_text() == before  # the old export is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "out"]  # no temporaries
    err = capsys.readouterr().err.strip().splitlines()
    assert all(line.startswith("error: ") for line in err) and len(err) == 7


def test_without_pyarrow_both_commands_exit_2_naming_the_extra(data, tmp_path):
    block = ("import sys, runpy; sys.modules['pyarrow'] = None; sys.argv = sys.argv[1:]; "
             "runpy.run_module(sys.argv[0], run_name='__main__')")
    root, originals = data
    for args in (["bimanual.export", "format=lerobot", f"root={root}", f"out={tmp_path / 'x'}"],
                 ["bimanual.lerobot", "import", str(tmp_path)]):
        got = subprocess.run([sys.executable, "-c", block, *args], cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
        assert got.returncode == 2, got.stderr
        lines = got.stderr.strip().splitlines()
        assert len(lines) == 1 and "pip install -e .[lerobot]" in lines[0], got.stderr
    assert not list(tmp_path.iterdir())


def test_import_command_line(data, tmp_path, capsys):
    out = exported(data, tmp_path / "out")
    lerobot.main(["import", str(out), "--root", str(tmp_path / "ds"), "--originals",
                  str(tmp_path / "orig")])
    said = capsys.readouterr().out
    assert "imported 3 episodes (16 steps)" in said and "python train.py env=zero_noise " \
        "scene=reference demos=3 data.root=" in said
    with pytest.raises(SystemExit, match="already exists"):
        lerobot.main(["import", str(out), "--root", str(tmp_path / "ds")])
    with pytest.raises(SystemExit, match="no LeRobot dataset at"):
        lerobot.main(["import", str(tmp_path / "nothing")])


@pytest.mark.slow
def test_export_import_train(tmp_path):
    """Real expert episodes out to LeRobot, in again as an imported dataset, and a smoke run
    trained on it (its own validation split generated beside it)."""
    from bimanual.demos import build_dataset
    from helpers import train

    build_dataset(load_env_config("zero_noise"), "train", 2, tmp_path / "src",
                  tmp_path / "src_orig", workers=1, progress=False)
    main([f"root={tmp_path / 'src'}", f"originals={tmp_path / 'src_orig'}", "format=lerobot",
          f"out={tmp_path / 'lerobot'}"])
    lerobot.main(["import", str(tmp_path / "lerobot"), "--root", str(tmp_path / "data" / "ds"),
                  "--originals", str(tmp_path / "data" / "orig")])
    r = train(["algo=bc", "demos=2", f"hydra.run.dir={tmp_path}/run"], tmp_path / "data")
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads((tmp_path / "run" / "results.json").read_text())
    back = load_dataset(dataset_dir(tmp_path / "data" / "ds", "zero_noise", "train", "reference"))
    assert res["dataset_identity"] == back.identity() and back.identity()["imported"] is True
