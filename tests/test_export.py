"""Export to robomimic's HDF5 layout: exact values, counts, masks, and refusals on bad input."""
import json

import h5py
import numpy as np
import pytest

from bimanual.config import load_env_config
from bimanual.dataset import DatasetError, load_dataset
from bimanual.demos import build_dataset
from bimanual.export import ExportError, export, main, valid_demos


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A real two-episode zero_noise dataset (the generation pipeline, one worker)."""
    root = tmp_path_factory.mktemp("datasets")
    build_dataset(load_env_config("zero_noise"), "train", 2, root,
                  tmp_path_factory.mktemp("originals"), workers=1, progress=False)
    return root


@pytest.mark.slow
def test_layout_counts_and_exact_values(root, tmp_path):
    out = export("zero_noise", tmp_path / "out.hdf5", root=root)
    ds = load_dataset(root / "reference" / "zero_noise" / "train")
    td = ds.data
    with h5py.File(out, "r") as f:
        data = f["data"]
        assert int(data.attrs["total"]) == td.shape[0]
        args = json.loads(data.attrs["env_args"])
        assert args["env_kwargs"]["fingerprint"] == ds.meta["fingerprint"]
        assert args["env_kwargs"]["noise_level"] == "zero_noise" and "not a robomimic env" in args["note"]
        assert sorted(data) == ["demo_0", "demo_1"]
        for i, sl in enumerate(ds.episode_slices()):
            g = data[f"demo_{i}"]
            n = sl.stop - sl.start
            assert int(g.attrs["num_samples"]) == n == ds.meta["lengths"][i]
            assert g["obs/observation"].shape == (n, 36) and g["actions"].shape == (n, 18)
            np.testing.assert_array_equal(g["obs/observation"][:], td["observation"][sl].numpy())
            np.testing.assert_array_equal(g["next_obs/observation"][:],
                                          td["next", "observation"][sl].numpy())
            np.testing.assert_array_equal(g["actions"][:], td["action"][sl].numpy())
            np.testing.assert_array_equal(g["rewards"][:], td["next", "reward"][sl].numpy()[:, 0])
            dones = g["dones"][:]
            assert dones.shape == (n,) and dones[-1] == 1 and dones[:-1].sum() == 0
        train, valid = set(f["mask/train"][:]), set(f["mask/valid"][:])
        assert train | valid == {b"demo_0", b"demo_1"} and not train & valid and train and valid
    assert [p.name for p in tmp_path.iterdir()] == ["out.hdf5"]  # no temporary file left


def test_valid_split_is_deterministic_and_sized():
    assert valid_demos(200, 0.1, 0) == valid_demos(200, 0.1, 0)
    assert len(valid_demos(200, 0.1, 0)) == 20 and valid_demos(200, 0.1, 1) != valid_demos(200, 0.1, 0)
    assert valid_demos(5, 0.0, 0) == set() and len(valid_demos(1, 0.5, 0)) == 0
    with pytest.raises(ExportError, match="valid_fraction"):
        valid_demos(10, 1.0, 0)


@pytest.mark.slow
def test_existing_output_needs_overwrite(root, tmp_path):
    out = tmp_path / "out.hdf5"
    out.write_bytes(b"keep me")
    with pytest.raises(SystemExit, match="overwrite=true"):
        main([f"root={root}", f"out={out}"])
    assert out.read_bytes() == b"keep me"
    main([f"root={root}", f"out={out}", "overwrite=true", "valid_fraction=0"])
    with h5py.File(out, "r") as f:
        assert len(f["mask/valid"]) == 0 and len(f["mask/train"]) == 2


@pytest.mark.slow
def test_missing_dataset_and_unknown_format(root, tmp_path):
    with pytest.raises(DatasetError, match=r"high_noise/train.*bimanual.demos env=high_noise scene=reference n=200"):
        export("high_noise", tmp_path / "x.hdf5", root=root)
    with pytest.raises(SystemExit, match="valid: robomimic"):
        main([f"root={root}", f"out={tmp_path / 'x.hdf5'}", "format=d4rl"])
    with pytest.raises(SystemExit, match="needs out="):
        main([f"root={root}"])
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_overwrite_replaces_an_export_and_never_another_folder(root, tmp_path):
    pytest.importorskip("pyarrow")
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "keep.txt").write_text("keep me")
    with pytest.raises(SystemExit, match="is not an export of this project"):
        main([f"root={root}", f"out={theirs}", "format=lerobot", "overwrite=true",
              f"originals={tmp_path}/none"])
    assert sorted(p.name for p in theirs.iterdir()) == ["keep.txt"]
    ours = tmp_path / "ours"
    for _ in range(2):  # an export is replaced by the next one
        main([f"root={root}", f"out={ours}", "format=lerobot", "overwrite=true",
              f"originals={tmp_path}/none"])
    assert (ours / "bimanual" / "source.json").is_file()
