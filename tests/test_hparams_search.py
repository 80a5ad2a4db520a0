"""Hyperparameter search end to end: an Optuna study through `train.py -m hparams_search=...`
on sqlite, its continuation, a killed sweep's trial failed and retried, the analysis, bad input."""
import json
import math
import signal
import sqlite3
import subprocess
import sys
import time

import optuna
import pytest
from omegaconf import OmegaConf
from hydra.core.override_parser.overrides_parser import OverridesParser
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

from helpers import ROOT, copy_smoke_data, train
from sweeps import hp_analysis
from sweeps.study import SearchSpaceError, parse_space, trial_overrides

FAST = ["algo.iterations=100", "eval.num_evals=1", "eval.rollouts=1", "eval.horizon=60"]


@pytest.fixture(scope="module")
def data(smoke_data, tmp_path_factory):
    return copy_smoke_data(smoke_data, tmp_path_factory.mktemp("search-data"))


def search(tmp, data, *args, trials=2, name="s", wait=True, beat=60):
    return train(["-m", "hparams_search=bc", f"hydra.sweeper.n_trials={trials}",
                  f"hydra.sweeper.storage=sqlite:///{tmp}/{name}.db", f"hydra.sweep.dir={tmp}/{name}",
                  f"hydra.sweeper.heartbeat_s={beat}", f"hydra.sweeper.grace_s={2 * beat}",
                  "progress=false", *args], data, timeout=600, wait=wait)


def trials_of(tmp, name="s"):
    return optuna.load_study(study_name="bc_zero_noise", storage=f"sqlite:///{tmp}/{name}.db").trials


def analyse(*args):
    return subprocess.run([sys.executable, "-m", "sweeps.hp_analysis", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_study_runs_on_two_workers_continues_and_is_analysed(data, tmp_path):
    workers = [search(tmp_path, data, *FAST, trials=3, wait=False) for _ in range(2)]
    for w in workers:  # two sweeps on one study share its trials (and the fresh smoke data)
        out = w.communicate(timeout=600)[0]
        assert w.returncode == 0, out
    trials = trials_of(tmp_path)
    assert [t.state.name for t in trials] == ["COMPLETE"] * 3
    assert sorted(p.name for p in (tmp_path / "s").glob("trial*")) == ["trial0", "trial1", "trial2"]
    for t in trials:  # each trial is a normal run whose best return is the objective
        res = json.loads((tmp_path / "s" / f"trial{t.number}" / "results.json").read_text())
        assert res["study"] == "bc_zero_noise" and res["trial"] == t.number == res["seed"]
        assert t.value == pytest.approx(res["best"]["return_mean"])
        assert res["budget"] == "smoke"
    # the same command with a larger target continues the study: one more trial
    r = search(tmp_path, data, *FAST, trials=4)
    assert r.returncode == 0, r.stdout + r.stderr
    assert [t.state.name for t in trials_of(tmp_path)] == ["COMPLETE"] * 4
    # and a finished study runs nothing
    r = search(tmp_path, data, *FAST, trials=4)
    assert r.returncode == 0 and len(trials_of(tmp_path)) == 4
    # continuing under other fixed settings is refused, and the study is left as it was
    r = search(tmp_path, data, *FAST[:-1], "eval.horizon=61", trials=5)
    assert r.returncode != 0 and "started with other settings" in r.stderr + r.stdout
    assert "eval.horizon" in r.stderr + r.stdout and len(trials_of(tmp_path)) == 4

    out = tmp_path / "tuned" / "best.yaml"
    a = analyse("study=bc_zero_noise", f"storage=sqlite:///{tmp_path}/s.db", f"out={out}")
    assert a.returncode == 0, a.stdout + a.stderr
    sets = hp_analysis.group_trials(trials_of(tmp_path))
    assert "rank" in a.stdout and f"{sets[0].score:.2f}" in a.stdout
    assert out.read_text().startswith("# @package algo")
    assert OmegaConf.to_container(OmegaConf.load(out)) == hp_analysis.as_config(sets[0].params)
    # the written set trains as an override: `tuned=<name>` sets exactly those keys
    tuned_dir = ROOT / "conf" / "train" / "tuned"
    (tuned_dir / "zz_test_study.yaml").write_text(out.read_text())
    try:
        r = subprocess.run([sys.executable, str(ROOT / "train.py"), "tuned=zz_test_study",
                            "--cfg", "job"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    finally:
        (tuned_dir / "zz_test_study.yaml").unlink()
    algo = OmegaConf.create(r.stdout).algo
    for key, value in hp_analysis.as_config(sets[0].params).items():
        assert OmegaConf.to_container(algo)[key] == value


@pytest.mark.slow
def test_killed_sweep_trial_is_failed_then_retried_from_its_checkpoint(data, tmp_path):
    args = ["algo.iterations=1600", "eval.num_evals=4", "eval.rollouts=1", "eval.horizon=60"]
    proc = search(tmp_path, data, *args, trials=1, wait=False, beat=1)
    ckpt = tmp_path / "s" / "trial0" / "checkpoint.pt"
    deadline = time.time() + 300
    while not ckpt.exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert ckpt.exists() and not (ckpt.parent / "results.json").exists(), "finished before the kill"
    assert [t.state.name for t in trials_of(tmp_path)] == ["RUNNING"]
    time.sleep(3)  # past the grace period: the trial's heartbeat has stopped
    r = search(tmp_path, data, *args, trials=1, beat=1)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "resuming" in r.stdout + r.stderr  # the retry continues the killed run's checkpoint
    first, retry = trials_of(tmp_path)
    assert first.state.name == "FAIL" and retry.state.name == "COMPLETE"
    assert retry.system_attrs["failed_trial"] == 0 and retry.params == first.params
    assert json.loads((ckpt.parent / "results.json").read_text())["trial"] == 0


def test_search_space_grammar():
    parser = OverridesParser.create()
    dists, widths, fixed = parse_space(
        {"algo.lr": "choice(1e-4, 5e-4)", "algo.batch_size": "range(128, 513, 128)",
         "algo.l2": "tag(log, interval(1e-6, 1e-3))", "algo.obsnorm": "none"},
        {"algo.hidden": {"layers": "choice(2, 3)", "units": "choice(256, 512)"}},
        ["algo.activation=choice(relu, tanh)", "demos=50"], parser)
    assert dists["algo.lr"] == CategoricalDistribution([1e-4, 5e-4])
    assert dists["algo.batch_size"] == IntDistribution(128, 512, step=128)
    assert dists["algo.l2"] == FloatDistribution(1e-6, 1e-3, log=True)
    assert dists["algo.activation"] == CategoricalDistribution(["relu", "tanh"])
    assert sorted(fixed) == ["algo.obsnorm=none", "demos=50"]
    assert trial_overrides({"algo.lr": 1e-4, "algo.hidden.layers": 3, "algo.hidden.units": 256},
                           widths) == ["algo.lr=0.0001", "algo.hidden=[256,256,256]"]
    with pytest.raises(SearchSpaceError, match="layers` and `units"):
        parse_space({}, {"algo.hidden": {"layers": "choice(2, 3)"}}, [], parser)
    with pytest.raises(SearchSpaceError, match="scalars"):
        parse_space({"algo.hidden": "choice([1,2],[3])"}, {}, [], parser)


def test_one_lucky_trial_does_not_beat_a_replicated_set():
    class T:
        def __init__(self, n, params, value):
            self.number, self.params, self.value = n, params, value
    a, b = {"algo.lr": 1e-4}, {"algo.lr": 5e-4}
    # a: four trials, mean 12; b: one trial at 12.5. Its own SEM (0 for n = 1) would rank b
    # first (12.5 against 12 - 0.82); the common s = std(a) = sqrt(8/3) makes it pay s in full
    trials = [T(0, a, 10.0), T(1, a, 14.0), T(2, a, 12.0), T(3, a, 12.0), T(4, b, 12.5)]
    sets = hp_analysis.group_trials(trials)
    s = math.sqrt(8 / 3)
    assert all(g.noise == pytest.approx(s) for g in sets)
    assert sets[0].params == a and sets[0].score == pytest.approx(12.0 - s / 2)
    assert sets[1].params == b and sets[1].score == pytest.approx(12.5 - s)
    assert sets[1].sem == pytest.approx(s)
    # two replicated sets pool their squared deviations: (4 + 4) + (1 + 1) over 3 + 1 dof
    more = hp_analysis.group_trials(trials[:4] + [T(5, b, 5.0), T(6, b, 7.0)])
    assert more[0].noise == pytest.approx(math.sqrt(10 / 4))
    # none repeated: the std of all trials
    assert hp_analysis.common_noise([hp_analysis.ParameterSet({}, [3.0], [0]),
                                     hp_analysis.ParameterSet({}, [5.0], [1])]) == \
        pytest.approx(math.sqrt(2.0))
    assert hp_analysis.as_config({"algo.lr": 1e-4, "algo.hidden.layers": 2,
                                  "algo.hidden.units": 256}) == {"lr": 1e-4, "hidden": [256, 256]}


@pytest.mark.slow
@pytest.mark.parametrize("args,msg", [
    (["hparams_search=nope"], "hparams_search"),  # Hydra lists the search spaces there are
    (["hydra.sweeper.storage=nosuchdriver://x/y"], "cannot open the Optuna storage"),
    (["algo=act"], "search space of another algorithm"),
])
def test_bad_input_is_refused(args, msg, data, tmp_path):
    r = search(tmp_path, data, *args)
    assert r.returncode != 0 and msg in r.stdout + r.stderr, r.stdout + r.stderr
    assert not list(tmp_path.glob("s/trial*"))


@pytest.mark.slow
def test_a_file_that_is_no_database_is_left_alone(data, tmp_path):
    (tmp_path / "s.db").write_text("my notes\n")
    r = search(tmp_path, data, *FAST)
    assert r.returncode != 0 and "is not an SQLite database" in r.stdout + r.stderr
    assert (tmp_path / "s.db").read_text() == "my notes\n"


@pytest.mark.slow
def test_analysis_of_a_missing_study_fails_cleanly(tmp_path):
    db = tmp_path / "x.db"
    r = analyse("study=nope", f"storage=sqlite:///{db}")
    assert r.returncode == 2 and "no study database" in r.stderr and not db.exists()
    optuna.create_study(study_name="other", storage=f"sqlite:///{db}")
    r = analyse("study=nope", f"storage=sqlite:///{db}")
    assert r.returncode == 2 and "studies there: other" in r.stderr
    with sqlite3.connect(db) as con:  # the existing study is untouched
        assert con.execute("select count(*) from studies").fetchone()[0] == 1

