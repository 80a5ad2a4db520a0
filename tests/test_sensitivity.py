"""The sensitivity design: covering arrays (checked by an independent counter), the two levels
of every hyperparameter, and design rows run through train.py."""
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir

from helpers import copy_smoke_data
from sweeps import covering, sensitivity

ROOT = Path(__file__).resolve().parents[1]
# the sizes this construction reaches (best known: 8, 10, 12 up to k = 11, 15, 16, 16, 17, 17)
ROWS_T3 = {4: 8, 5: 10, **{k: 12 for k in range(6, 12)}, 12: 15, 13: 16, 14: 16, 15: 17, 16: 17}
# CAN(2, k, 2) is known exactly: the smallest N with C(N-1, ceil(N/2)) >= k
ROWS_T2 = {**{k: 4 for k in (2, 3)}, 4: 5, **{k: 6 for k in range(5, 11)},
           **{k: 7 for k in range(11, 16)}, 16: 8}
DESIGNS = {"bc": (7, 12), "dagger": (9, 12), "gail": (15, 17), "ibc": (12, 15), "act": (9, 12),
           "diffusion": (5, 10)}  # algorithm: (k, rows)


def covers(rows, t: int) -> bool:
    """Every t columns show all 2^t patterns (counted as sets of tuples)."""
    rows = [tuple(int(x) for x in r) for r in rows]
    assert all(set(r) <= {0, 1} for r in rows)
    want = set(itertools.product((0, 1), repeat=t))
    return all({tuple(r[c] for c in cols) for r in rows} == want
               for cols in itertools.combinations(range(len(rows[0])), t))


# ------------------------------------------------------------------------ covering arrays
@pytest.mark.slow
@pytest.mark.parametrize("k", range(4, 17))
def test_strength_3_covering_arrays_cover_every_triple(k):
    a = covering.covering_array(k, 3)
    assert a.shape == (ROWS_T3[k], k)
    assert covers(a, 3) and covering.uncovered(a, 3) == []


@pytest.mark.parametrize("k", range(2, 17))
def test_strength_2_covering_arrays_are_optimal(k):
    a = covering.covering_array(k, 2)
    assert a.shape == (ROWS_T2[k], k) and covers(a, 2)


@pytest.mark.parametrize("k", [18, 24])
def test_doubling_beyond_the_cyclic_search(k):
    a = covering.covering_array(k, 3)  # strength 3 and 2 on k/2 columns, stacked
    assert a.shape == (ROWS_T3[k // 2] + ROWS_T2[k // 2], k) and covers(a, 3)


def test_the_independent_counter_sees_a_gap():
    a = covering.covering_array(6, 3)
    keep = [r for r in range(len(a)) if tuple(a[r, :3]) != (1, 1, 1)]  # 111 gone from 0-2
    assert covers(a, 3) and not covers(a[keep], 3)
    assert ((0, 1, 2), 7) in covering.uncovered(a[keep], 3)


def test_design_is_the_factorial_up_to_four_factors():
    for k in range(1, 5):
        rows, name = covering.design(k)
        assert name == "factorial" and len(rows) == 2 ** k
        assert len({tuple(r) for r in rows.tolist()}) == 2 ** k
    rows, name = covering.design(5)
    assert name == "covering t=3" and len(rows) == 10 and covers(rows, 3)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "sweeps.covering", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_cli_prints_the_rows_the_same_in_every_process():
    first, second = cli("k=12", "strength=3"), cli("k=12", "strength=3")
    assert first.returncode == 0, first.stderr
    assert first.stdout == second.stdout  # deterministic: fresh processes, same rows
    lines = first.stdout.split()
    assert len(lines) == 15 and all(len(x) == 12 and set(x) <= {"0", "1"} for x in lines)
    assert lines == ["".join(map(str, r)) for r in covering.covering_array(12, 3).tolist()]
    assert covers([[int(c) for c in x] for x in lines], 3)
    assert cli("k=5").stdout.split() == ["".join(map(str, r))
                                         for r in covering.covering_array(5).tolist()]


@pytest.mark.parametrize("args,msg", [
    ([], "k is missing"), (["k=x"], "must be an integer"), (["n=3"], "is not an argument"),
    (["k=2", "strength=3"], "k=2 must be an integer >= 3 (= strength)"),
    (["k=6", "strength=4"], "strength=4 is not supported"),
])
def test_cli_bad_arguments(args, msg):
    r = cli(*args)
    assert r.returncode == 2 and msg in r.stderr and r.stdout == ""


# ---------------------------------------------------------------------------------- levels
def composed(algo, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "train"), version_base=None):
        return compose(config_name="config",
                       overrides=["experiment=sensitivity", f"algo={algo}", *overrides])


def pairs(algo, *overrides):
    from algorithms.config import typed_config

    cfg = composed(algo, *overrides)
    return sensitivity.levels(sensitivity.load_factors(algo), typed_config(cfg.algo), 0.15)


def test_levels_by_hand():
    bc = pairs("bc")
    assert bc == {"lr": (4.25e-4, 5.75e-4), "batch_size": (109, 147),
                  "hidden": ([435] * 3, [589] * 3), "activation": ("relu", "tanh"),
                  "obsnorm": ("none", "expertdata"), "l1": (8.5e-5, 1.15e-4),
                  "l2": (8.5e-5, 1.15e-4)}
    dagger = pairs("dagger")
    assert dagger["beta_decay"] == (0.9, 0.97) and dagger["epochs"] == (54, 74)  # clipped
    assert dagger["lr"] == (4.25e-5, 5.75e-5) and dagger["l1"] == (8.5e-7, 1.15e-6)
    gail = pairs("gail")
    assert gail["lam"] == (0.9, 0.99) and gail["vf_hidden"] == ([109, 109], [147, 147])
    assert gail["damping"] == (0.255, 0.345) and gail["disc_activation"] == ("relu", "tanh")
    ibc = pairs("ibc")
    assert ibc["dropout"] == (0.0, 0.15) and ibc["depth"] == (3, 5)  # 0 has no +-15 %
    assert ibc["counter_examples"] == (27, 37)
    act = pairs("act")  # the examples of the authors' reference code: lr, batch, hidden 105 / 150
    assert act["lr"] == (8.5e-5, 1.15e-4) and act["batch_size"] == (218, 294)
    assert act["heads"] == (3, 5) and act["hidden"] == (105, 150)
    assert all(h % n == 0 for h in act["hidden"] for n in act["heads"])
    assert act["activation"] == ("relu", "gelu") and act["dropout"] == (0.085, 0.115)
    diffusion = pairs("diffusion")
    assert diffusion["diffusion_steps"] == (85, 115) and diffusion["warmup_steps"] == (425, 575)


@pytest.mark.slow
def test_levels_centre_on_the_composed_config():
    assert pairs("bc", "algo.lr=1e-3")["lr"] == (8.5e-4, 1.15e-3)
    assert pairs("diffusion", "budget=cpu")["batch_size"] == (109, 147)  # cpu budget: 128
    assert pairs("act", "algo.dropout=0.0")["dropout"] == (0.0, 0.15)
    assert pairs("act", "algo.heads=8", "algo.hidden=256")["hidden"] == (189, 315)  # lcm(7, 9)


@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(DESIGNS))
def test_each_algorithm_design_row(algo):
    k, n = DESIGNS[algo]
    assert sensitivity.design_rows(algo) == ",".join(map(str, range(n)))
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "train"), version_base=None):
        cfg = compose(config_name="config", return_hydra_config=True,
                      overrides=["experiment=sensitivity", f"algo={algo}"])
        assert cfg.hydra.sweeper.params["sensitivity.row"] == ",".join(map(str, range(n)))
    assert (cfg.demos, cfg.seed, cfg.env.name) == (200, 0, "zero_noise")
    rows, _ = covering.design(k)
    expected = pairs(algo)  # each setting's (level 0, level 1), checked by hand above
    for row in (0, n - 1):
        cfg = composed(algo, f"sensitivity.row={row}")
        centre = dict(cfg.algo)
        rec = sensitivity.apply_row(cfg)
        assert set(rec) == {"row", "rows", "design", "k", "perturbation", "levels", "values",
                            "centre"}
        assert (rec["row"], rec["rows"], rec["k"], rec["design"]) == (row, n, k, "covering t=3")
        assert list(rec["levels"].values()) == rows[row].tolist()
        for key, value in rec["values"].items():
            name = key.removeprefix("algo.")
            assert cfg.algo[name] == value and rec["centre"][key] == centre[name]
            assert value == expected[name][rec["levels"][key]]  # the row's level picks it
        json.dumps(rec)  # JSON-able as it is


def test_no_sensitivity_node_changes_nothing():
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "train"), version_base=None):
        cfg = compose(config_name="config", overrides=["algo=bc"])
    before = dict(cfg.algo)
    assert sensitivity.apply_row(cfg) is None and dict(cfg.algo) == before


# ------------------------------------------------------------------------------ bad input
@pytest.fixture()
def spec_dir(tmp_path, monkeypatch):
    """Design files in a temporary conf/sensitivity."""
    monkeypatch.setattr(sensitivity, "SPEC_DIR", tmp_path)

    def write(algo, spec):
        (tmp_path / f"{algo}.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    return write


def failure(algo, *overrides) -> str:
    cfg = composed(algo, *overrides)
    before = dict(cfg.algo)
    with pytest.raises(ValueError) as err:
        sensitivity.apply_row(cfg)
    assert dict(cfg.algo) == before  # nothing was changed
    return str(err.value)


@pytest.mark.slow
def test_bad_rows():
    assert "sensitivity.row=12 is out of range" in failure("bc", "sensitivity.row=12")
    assert "sensitivity.row=0..11" in failure("bc", "sensitivity.row=-1")
    assert "sensitivity.row is not set" in failure("bc")
    assert "sensitivity.perturbation=1.5 must lie in (0, 1)" in failure(
        "bc", "sensitivity.row=0", "sensitivity.perturbation=1.5")
    msg = failure("bc", "sensitivity.row=0", "algo.l1=0")
    assert "algo.l1=0 has no +-15%" in msg and "zero_levels" in msg and "bc.yaml" in msg
    assert "algo.lr=-1" in failure("bc", "sensitivity.row=0", "algo.lr=-1")  # the centre itself


def test_bad_design_files(spec_dir):
    spec_dir("bc", {"lr": "numeric", "lrr": "numeric"})
    msg = failure("bc", "sensitivity.row=0")
    assert "algo.lrr is not a setting of bc; valid keys" in msg
    assert "has no sensitivity design" in failure("dagger", "sensitivity.row=0")
    spec_dir("bc", {"activation": ["relu", "tanh", "gelu"]})
    assert "must be two different options" in failure("bc", "sensitivity.row=0")
    spec_dir("bc", {"lr": {"clip": 1}})
    assert "lr.clip is not an option" in failure("bc", "sensitivity.row=0")
    spec_dir("bc", {"activation": "numeric"})
    assert "algo.activation='tanh' is not numeric" in failure("bc", "sensitivity.row=0")
    spec_dir("act", {"enc_layers": "numeric"})  # 1 +- 15 % rounds to 1
    assert "both levels of algo.enc_layers are 1" in failure("act", "sensitivity.row=0")
    # heads 3 / 5 with hidden 109 / 147 (not kept divisible): some row cannot work
    spec_dir("act", {"hidden": "numeric", "heads": "numeric"})
    msg = failure("act", "sensitivity.row=0")
    assert "design is impossible" in msg and "divisible by algo.heads" in msg


def test_a_small_design_is_the_full_factorial(spec_dir):
    spec_dir("bc", {"lr": "numeric", "batch_size": "numeric", "activation": ["relu", "tanh"]})
    assert sensitivity.design_rows("bc") == "0,1,2,3,4,5,6,7"
    rec = sensitivity.apply_row(composed("bc", "sensitivity.row=6"))
    assert rec["design"] == "factorial" and rec["rows"] == 8
    assert rec["levels"] == {"algo.lr": 1, "algo.batch_size": 1, "algo.activation": 0}
    assert rec["values"] == {"algo.lr": 5.75e-4, "algo.batch_size": 147, "algo.activation": "relu"}


# ---------------------------------------------------------------------- through train.py
@pytest.fixture(scope="module")
def data(smoke_data, tmp_path_factory):
    return copy_smoke_data(smoke_data, tmp_path_factory.mktemp("sensitivity-data"))


def train(args, data):
    flags = [a for a in args if a.startswith("-")]
    cmd = [sys.executable, str(ROOT / "train.py"), *flags, "experiment=[smoke,sensitivity]",
           "algo=bc", "demos=2", f"data.root={data}/ds", f"data.originals={data}/orig",
           "progress=false", *[a for a in args if not a.startswith("-")]]
    env = dict(os.environ, WANDB_MODE="disabled", MUJOCO_GL="egl")
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=400)


def expected_record(row):
    with initialize_config_dir(config_dir=str(ROOT / "conf" / "train"), version_base=None):
        cfg = compose(config_name="config", overrides=[
            "experiment=[smoke,sensitivity]", "algo=bc", f"sensitivity.row={row}"])
    return sensitivity.apply_row(cfg)


@pytest.mark.slow
def test_one_design_row_through_train(data, tmp_path):
    run = tmp_path / "run"
    r = train(["sensitivity.row=5", f"hydra.run.dir={run}"], data)
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads((run / "results.json").read_text())
    want = expected_record(5)
    assert res["sensitivity"] == json.loads(json.dumps(want))
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["sensitivity"]["row"] == 5
    for key, value in want["values"].items():
        assert saved["algo"][key.removeprefix("algo.")] == value
    assert "sensitivity.row=5" in res["overrides"]


@pytest.mark.slow
def test_two_rows_as_a_multirun_in_their_own_directories(data, tmp_path):
    r = train(["-m", "sensitivity.row=0,1", f"hydra.sweep.dir={tmp_path}/sweep"], data)
    assert r.returncode == 0, r.stdout + r.stderr
    found = sorted((tmp_path / "sweep").rglob("results.json"))
    assert len(found) == 2 and len({p.parent for p in found}) == 2
    by_row = {json.loads(p.read_text())["sensitivity"]["row"]: p.parent for p in found}
    assert sorted(by_row) == [0, 1]
    for row, folder in by_row.items():
        assert f"sensitivity.row={row}" in folder.name
        assert yaml.safe_load((folder / "config.yaml").read_text())["algo"]["lr"] == \
            expected_record(row)["values"]["algo.lr"]


@pytest.mark.slow
def test_a_row_out_of_range_fails_before_anything_is_written(data, tmp_path):
    run = tmp_path / "bad"
    r = train(["sensitivity.row=12", f"hydra.run.dir={run}"], data)
    assert r.returncode == 2
    assert "error: sensitivity.row=12 is out of range" in r.stderr and "0..11" in r.stderr
    left = [p.name for p in run.iterdir()] if run.exists() else []
    assert set(left) <= {"train.log"}  # Hydra's own (empty) log; no config or checkpoint
