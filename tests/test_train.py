"""train.py end to end: a smoke run of each algorithm, sweeps and multiruns, budgets, bad input."""
import json

import pytest

from helpers import ROOT, train
from train_runs import check_results, evaluate


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["bc", "dagger", "act", "diffusion", "ibc", "gail"])
def test_smoke_run_of_each_algorithm_and_its_exact_reevaluation(algo, data, tmp_path):
    r = train([f"algo={algo}", f"hydra.run.dir={tmp_path}/run"], data)
    assert r.returncode == 0, r.stdout + r.stderr
    res = check_results(tmp_path / "run", algo)
    before = sorted(p.name for p in (tmp_path / "run").iterdir())
    e = evaluate([f"run={tmp_path}/run"])
    assert e.returncode == 0, e.stdout + e.stderr
    out = json.loads((tmp_path / "run" / "eval" / "best_zero_noise_train_r2_s0.json").read_text())
    assert out["reproduces_stored"] is True
    for key in ("returns", "lengths", "successes"):  # rollout for rollout
        assert out["evaluation"][key] == res["best"][key], key
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == sorted(before + ["eval"])


@pytest.mark.slow
def test_finished_run_is_never_overwritten(data, tmp_path):
    sweep = ["-m", "algo=bc", f"hydra.sweep.dir={tmp_path}", "hydra.sweep.subdir=run"]
    assert train(sweep, data).returncode == 0
    before = (tmp_path / "run" / "results.json").read_text()
    again = train(sweep, data)  # a sweep run again keeps its finished runs
    assert again.returncode == 0 and "is finished: kept" in again.stdout + again.stderr
    other = train(sweep + ["algo.lr=1e-3"], data)  # ... only when they are the same runs
    assert other.returncode != 0 and "made with other settings" in other.stdout + other.stderr
    single = train(["algo=bc", f"hydra.run.dir={tmp_path}/run"], data)
    assert single.returncode != 0 and "never overwritten" in single.stderr
    assert (tmp_path / "run" / "results.json").read_text() == before
    assert sorted(p.name for p in (tmp_path / "run").iterdir() if p.suffix == ".json") == \
        ["results.json", "starts.json"]  # the refused sweep left no failed.json in the finished run


@pytest.mark.slow
def test_parallel_sweep_from_a_fresh_checkout(tmp_path):
    """Two parallel jobs need the same missing dataset: one generates (with two worker
    processes of its own, spawned from a joblib worker), the other waits."""
    fresh = tmp_path / "fresh-data"
    r = train(["-m", "algo=bc,dagger", "hydra/launcher=parallel", "data.workers=2",
               f"hydra.sweep.dir={tmp_path}/sweep"], fresh)
    assert r.returncode == 0, r.stdout + r.stderr
    runs = [json.loads(p.read_text()) for p in sorted((tmp_path / "sweep").rglob("results.json"))]
    assert sorted(r["algorithm"] for r in runs) == ["bc", "dagger"]
    assert runs[0]["dataset_identity"] == runs[1]["dataset_identity"]  # one dataset, made once
    level = fresh / "ds" / "reference" / "zero_noise"
    assert not list(level.glob(".*.parts-*"))  # the generator's parts are gone


@pytest.mark.slow
def test_a_failing_job_is_reported_and_the_others_finish(warm, tmp_path):
    r = train(["-m", "algo=bc", "algo.lr=1e-3,-1", f"hydra.sweep.dir={tmp_path}/sweep"], warm)
    assert r.returncode != 0
    assert "algo.lr=-1" in r.stdout + r.stderr
    done = list((tmp_path / "sweep").rglob("results.json"))
    failed = list((tmp_path / "sweep").rglob("failed.json"))
    assert len(done) == 1 and len(failed) == 1
    record = json.loads(failed[0].read_text())
    assert "algo.lr=-1" in record["overrides"] and "algo.lr" in record["error"]


@pytest.mark.slow
def test_command_line_beats_the_budget(warm, tmp_path):
    r = train(["algo=bc", "algo.iterations=300", f"hydra.run.dir={tmp_path}/run"], warm)
    assert r.returncode == 0, r.stdout + r.stderr
    res = check_results(tmp_path / "run", "bc")
    assert [e["step"] for e in res["evaluations"]] == [150, 300]


def test_budgets_compose_in_order():
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(ROOT / "conf" / "train"), version_base=None):
        def algo(*overrides):
            return compose(config_name="config", overrides=list(overrides)).algo
        paper = algo("algo=dagger")
        assert (paper.rollouts_per_round, paper.epochs, paper.max_updates_per_round) == (16, 64, None)
        cpu = algo("algo=dagger", "budget=cpu")
        assert (cpu.rollouts_per_round, cpu.max_updates_per_round) == (4, 2000)
        assert algo("algo=act").max_batches_per_epoch is None and algo("algo=act").epochs == 100
        assert algo("algo=diffusion").batch_size == 512 and algo("algo=diffusion").epochs == 50
        assert algo("algo=bc", "experiment=smoke").iterations == 200
        assert algo("algo=bc", "experiment=smoke", "algo.iterations=3000").iterations == 3000
        assert algo("algo=act", "budget=cpu", "algo.max_batches_per_epoch=7").max_batches_per_epoch == 7


@pytest.mark.slow
@pytest.mark.parametrize("override,msg", [
    (["algo=nope"], "bc"),  # Hydra lists the valid choices
    (["env=nope"], "zero_noise"),
    (["algo.lr=0"], "algo.lr"),
    (["algo.batch_size=-1"], "algo.batch_size"),
    (["budget=other"], "paper"),  # Hydra lists the valid budgets
    (["eval.starts=other"], "valid: train, val"),
    (["+algo.lrr=1"], "algo.lrr is not a setting of bc (did you mean algo.lr?); valid keys"),
    (["device=tpu"], "valid: auto | cpu | cuda"),
    (["precision=16"], "valid: 32, tf32, bf16"),
    (["demos=3"], "holds 2"),
    (["env.controller.kp=25"], "another scene/controller/task/expert config"),
    (["eval.workers=3"], "eval.rollouts=2 must be a multiple of eval.workers=3"),
    (["run_tag=x/../../.."], "run_tag='x/../../..' is not a label"),
])
def test_bad_input_fails_before_training(override, msg, warm, tmp_path):
    r = train([*override, f"hydra.run.dir={tmp_path}/bad"], warm)
    assert r.returncode == 2
    assert msg in r.stderr and r.stderr.strip().count("\n") == 0, r.stderr  # one line
    assert not (tmp_path / "bad").exists()  # no run folder left to count as unfinished


@pytest.mark.slow
def test_a_run_and_a_multirun_end_with_their_summaries(warm, tmp_path):
    one = train(["algo=bc", f"hydra.run.dir={tmp_path}/one"], warm)
    assert one.returncode == 0, one.stderr
    last = [ln for ln in (one.stdout + one.stderr).splitlines() if "[train]" in ln][-1]
    assert "best evaluation" in last and "success" in last and str(tmp_path / "one") in last
    sweep = ["-m", "algo=bc", "algo.lr=1e-3,-1", f"hydra.sweep.dir={tmp_path}/sweep"]
    r = train(sweep, warm)
    out = r.stdout + r.stderr
    assert r.returncode != 0  # a job failed: Hydra says so, and the table still comes
    assert "1 done, 0 kept as finished, 1 failed; report: python -m sweeps.report runs=" in out
    assert "algo.lr=-1" in out.split("job  state")[1]  # the failed job's one-line reason
    again = train(["-m", "algo=bc", "algo.lr=1e-3", f"hydra.sweep.dir={tmp_path}/sweep"], warm)
    assert "0 done, 1 kept as finished, 0 failed" in again.stdout + again.stderr
    assert not list((tmp_path / "sweep").glob(".multirun-*"))  # the status files are gone
