"""train.py end to end: smoke runs, multirun, resume after a kill, bad input."""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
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
                          "training", "validation", "device"} | (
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
    assert res["best"]["return_mean"] == max(e["return_mean"] for e in res["evaluations"])
    assert res["train_wall_s"] > 0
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
    assert res["code"] == [provenance.code_version()]  # the code and libraries that made it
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
def test_a_record_is_evaluated_again_without_its_data(data, tmp_path):
    """A copy of a finished run on a machine without its data (the record as `sweeps.records`
    ships it): its evaluation starts are regenerated from the recorded seeds, checked against
    their checksums, and the stored rollouts come back bit for bit; no dataset is generated."""
    r = train(["algo=bc", f"hydra.run.dir={tmp_path}/run"], data)
    assert r.returncode == 0, r.stdout + r.stderr
    rec, fresh = tmp_path / "rec", tmp_path / "fresh"
    shutil.copytree(tmp_path / "run", rec, ignore=shutil.ignore_patterns("checkpoint.pt", "logs"))
    cfg = (rec / "config.yaml").read_text()
    cfg = cfg.replace(f"{data}/ds", f"{fresh}/ds").replace(f"{data}/orig", f"{fresh}/orig")
    (rec / "config.yaml").write_text(cfg)
    e = evaluate([f"run={rec}", "name=fresh"])
    assert e.returncode == 0, e.stdout + e.stderr
    out = json.loads((rec / "eval" / "fresh.json").read_text())
    assert out["reproduces_stored"] is True and out["starts_checked"] is True
    assert "regenerated here from their seeds" in out["starts_source"]
    assert "bit-identical: all 2" in e.stdout + e.stderr
    assert not fresh.exists()  # nothing generated: no expert episode, no dataset
    # a local set of original demos that is not the run's is noticed and not used
    tag = json.loads((rec / "starts.json").read_text())["demo_fingerprint"]
    (fresh / "orig" / tag).mkdir(parents=True)
    from bimanual.course import load_demos, save_demos

    other = load_demos(data / "orig" / tag / "train.npz")
    for d in other:
        d.lift_height += 0.001
    save_demos(other, fresh / "orig" / tag / "train.npz")
    e = evaluate([f"run={rec}", "name=other_local"])
    out = json.loads((rec / "eval" / "other_local.json").read_text())
    assert out["reproduces_stored"] is True and "holds another set" in out["starts_source"]
    # a record from before starts.json, without its data: the benchmark's committed expert set
    # gives the starts (still no dataset generated), and the verdict says they are not the run's
    shutil.rmtree(fresh)
    (rec / "starts.json").unlink()
    e = evaluate([f"run={rec}", "name=old_record"])
    assert e.returncode == 0, e.stdout + e.stderr
    out = json.loads((rec / "eval" / "old_record.json").read_text())
    assert "benchmark's expert set" in out["starts_source"] and out["starts_checked"] is False
    assert "of another identity than the run's" in out["starts_source"]
    assert not (fresh / "ds").exists()


@pytest.mark.slow
def test_a_stored_evaluation_that_does_not_reproduce_says_why(data, tmp_path):
    r = train(["algo=bc", f"hydra.run.dir={tmp_path}/run"], data)
    assert r.returncode == 0, r.stdout + r.stderr
    best = tmp_path / "run" / "policy" / "config.json"
    state = json.loads(best.read_text())
    assert state["code"] == [provenance.code_version()]
    state["evaluation"]["returns"][0] += 1.0  # a stored number this code does not make
    best.write_text(json.dumps(state))
    e = evaluate([f"run={tmp_path}/run", "name=same_code"])
    assert e.returncode == 0, e.stdout + e.stderr
    out = json.loads((tmp_path / "run" / "eval" / "same_code.json").read_text())
    assert out["reproduces_stored"] is False
    if provenance.code_version()["dirty"]:  # edited, uncommitted files: the same edits? unknown
        assert out["why_not"] == ["uncommitted edits when it was made", "uncommitted edits here"]
    else:  # a clean checkout (CI): the same code cannot explain it
        assert "reproducibility bug" in out["why_not"][0]
    state["code"] = [{**state["code"][0], "commit": "0" * 40,
                      "packages": {**state["code"][0]["packages"], "mujoco": "3.0.0"}}]
    best.write_text(json.dumps(state))
    e = evaluate([f"run={tmp_path}/run", "name=other_code"])
    assert e.returncode == 0 and "commit 000000000000 made it" in e.stdout + e.stderr
    out = json.loads((tmp_path / "run" / "eval" / "other_code.json").read_text())
    assert any("mujoco 3.0.0 made it" in w for w in out["why_not"])
    del state["code"]  # a policy from before code was recorded
    best.write_text(json.dumps(state))
    e = evaluate([f"run={tmp_path}/run", "name=no_record"])
    assert "records no code version" in e.stdout + e.stderr


def test_code_differences_name_what_changed():
    now = {"commit": "b" * 40, "dirty": False, "packages": {"torch": "2.14.1", "mujoco": "4.0.1"}}
    assert provenance.differences([now], now) == []
    assert provenance.differences(None, now) == provenance.differences([], now) != []
    old = {"commit": "a" * 40, "dirty": True, "packages": {"torch": "2.14.1"}}
    assert provenance.differences([old, now], now) == [
        "commit aaaaaaaaaaaa made it, this checkout is bbbbbbbbbbbb",
        "uncommitted edits when it was made", "mujoco None made it, this is 4.0.1"]
    assert provenance.differences([now], {**now, "dirty": True}) == ["uncommitted edits here"]
    assert "reproducibility bug" in provenance.why_not_reproduced([now], now)[0]
    assert provenance.why_not_reproduced([old], now)[0].startswith("commit aaaaaaaaaaaa")
    before = {**now, "seed_scheme": 1}
    assert provenance.differences([before], {**now, "seed_scheme": 2}) == [
        "its random draws followed seed scheme 1, this code follows 2 (scheme 1 drew over the "
        "whole batch, so a rollout depended on the rollouts beside it)"]
    assert provenance.differences([now], {**now, "seed_scheme": 2})  # unrecorded: scheme 1
    version = provenance.code_version()
    assert set(version) == {"commit", "dirty", "packages", "seed_scheme", "numerics"}
    pinned = version["numerics"]
    assert pinned["pinned"] and pinned["numpy"]["active"] == ["X86_V3"]
    assert provenance.numerics_differences(pinned, {**pinned, "cpu": "another"}) == []
    native = {**pinned, "pinned": False, "mode": "native", "problems": []}
    assert provenance.numerics_differences(pinned, native) == [
        f"this process runs with unpinned CPU numerics on {pinned['cpu']} (native mode)"]
    assert provenance.numerics_differences(native, native) == []  # same CPU, both native
    assert "before runs recorded their CPU numerics" in provenance.numerics_differences(
        None, pinned)[0]
    assert set(version["packages"]) == set(provenance.PACKAGES)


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
def test_evaluation_on_held_out_starts(warm, tmp_path):
    r = train(["algo=bc", "eval.starts=val", f"hydra.run.dir={tmp_path}/run"], warm)
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads((tmp_path / "run" / "results.json").read_text())
    assert res["eval_starts"] == "val"
    val = list(warm.glob("orig/*/val.npz"))
    train_demos = list(warm.glob("orig/*/train.npz"))
    from bimanual.course import load_demos
    assert val and not ({d.seed for d in load_demos(val[0])}
                        & {d.seed for d in load_demos(train_demos[0])})


@pytest.mark.slow
def test_evaluation_stepped_by_two_processes_and_reevaluated_alike(warm, tmp_path):
    r = train(["algo=bc", "eval.workers=2", f"hydra.run.dir={tmp_path}/run"], warm)
    assert r.returncode == 0, r.stdout + r.stderr
    res = check_results(tmp_path / "run", "bc")
    e = evaluate([f"run={tmp_path}/run"])  # the run's eval.workers by default
    assert e.returncode == 0, e.stdout + e.stderr
    (out,) = (tmp_path / "run" / "eval").glob("*.json")
    again = json.loads(out.read_text())
    assert again["workers"] == 2 and again["reproduces_stored"] is True
    assert again["evaluation"]["returns"] == res["best"]["returns"]


@pytest.mark.slow
def test_any_rollout_count_keeps_the_stored_rollouts(warm, tmp_path):
    """A stochastic BC run scored by 4 rollouts: re-evaluated with 2, 6, or split over two
    processes, its first rollouts are the stored ones, rollout for rollout."""
    r = train(["algo=bc", "eval.rollouts=4", f"hydra.run.dir={tmp_path}/run"], warm)
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads((tmp_path / "run" / "results.json").read_text())
    stored = res["best"]
    assert len(set(stored["returns"])) > 1  # the rollouts are different episodes
    for n, extra in ((2, []), (6, []), (4, ["eval.workers=2"])):
        e = evaluate([f"run={tmp_path}/run", f"rollouts={n}", f"name=r{n}", *extra])
        assert e.returncode == 0, e.stdout + e.stderr
        out = json.loads((tmp_path / "run" / "eval" / f"r{n}.json").read_text())
        kept = min(n, 4)
        assert out["compared_rollouts"] == kept and out["reproduces_stored"] is True, out
        assert out["evaluation"]["returns"][:kept] == stored["returns"][:kept]
        assert f"bit-identical: all {kept} of the stored evaluation's rollouts" in e.stdout


@pytest.mark.slow
def test_resume_after_kill_matches_uninterrupted_run(data, tmp_path):
    args = ["algo=bc", "algo.iterations=1600", "eval.num_evals=4"]
    full = train(args + [f"hydra.run.dir={tmp_path}/full"], data)
    assert full.returncode == 0, full.stdout + full.stderr
    ref = json.loads((tmp_path / "full" / "results.json").read_text())
    run_dir = tmp_path / "killed"
    proc = train(args + [f"hydra.run.dir={run_dir}"], data, wait=False)
    deadline = time.time() + 240
    while not (run_dir / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (run_dir / "checkpoint.pt").exists() and not (run_dir / "results.json").exists(), \
        "the run finished before it could be killed"
    resumed = train(args + [f"hydra.run.dir={run_dir}"], data)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "resuming" in resumed.stdout + resumed.stderr
    got = json.loads((run_dir / "results.json").read_text())
    strip = lambda r: [(e["step"], e["return_mean"], e["success_rate"], e["env_steps"])  # noqa: E731
                       for e in r["evaluations"]]
    assert strip(got) == strip(ref)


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
def test_a_checkpoint_is_resumed_only_by_its_own_settings(warm, tmp_path):
    args = ["algo=bc", f"hydra.run.dir={tmp_path}/run"]
    assert train(args, warm).returncode == 0
    (tmp_path / "run" / "results.json").unlink()  # as if killed after the last checkpoint
    ckpt = (tmp_path / "run" / "checkpoint.pt").read_bytes()
    other = train(args + ["algo.lr=1e-3"], warm)
    assert other.returncode != 0 and "differs in: algo" in other.stderr
    assert (tmp_path / "run" / "checkpoint.pt").read_bytes() == ckpt  # untouched
    assert train(args, warm).returncode == 0  # its own settings resume it


@pytest.mark.slow
def test_reevaluation_elsewhere_and_bad_input(warm, tmp_path):
    import shutil

    run = tmp_path / "run"
    assert train(["algo=bc", f"hydra.run.dir={run}"], warm).returncode == 0
    e = evaluate([f"run={run}", "ckpt=last", "rollouts=3", "env=high_noise", "name=transfer"])
    assert e.returncode == 0, e.stdout + e.stderr
    out = json.loads((run / "eval" / "transfer.json").read_text())
    assert out["env"] == "high_noise" and out["trained_env"] == "zero_noise"
    assert len(out["evaluation"]["returns"]) == 3 and out["same_settings_as_stored"] is False
    # bad input: an error naming the file, nothing in the run directory changes
    snapshot = {p.name: p.stat().st_mtime_ns for p in run.rglob("*")}
    for args, msg in ((["run=" + str(tmp_path / "none")], "none: no such directory"),
                      (["run=" + str(tmp_path)], "is a folder of runs (1 inside), not a run: pick one"),
                      ([f"run={run}", "ckpt=middle"], "valid: best, last"),
                      ([f"run={run}", "name=../../escape"], "name='../../escape' is not a label")):
        bad = evaluate(args)
        assert bad.returncode != 0 and msg in bad.stderr, bad.stderr
    other = tmp_path / "other"
    shutil.copytree(run, other)
    (other / "policy" / "model.safetensors").write_bytes(b"not a checkpoint")
    bad = evaluate([f"run={other}"])
    assert bad.returncode != 0 and "is not the file its config.json was written with" in bad.stderr
    (other / "checkpoint.pt").unlink()  # a finished run's record without its checkpoint
    bad = evaluate([f"run={other}", "ckpt=last"])
    assert bad.returncode != 0 and "is the record of a finished run" in bad.stderr
    assert re.search(r"`python train\.py [^`]*algo=bc[^`]*`", bad.stderr), bad.stderr  # how to get it back
    (other / "config.yaml").write_text((run / "config.yaml").read_text().replace("name: bc", "name: act", 1))
    shutil.copy(run / "policy" / "model.safetensors", other / "policy" / "model.safetensors")
    bad = evaluate([f"run={other}"])
    assert bad.returncode != 0 and "holds a 'bc' policy" in bad.stderr
    assert snapshot == {p.name: p.stat().st_mtime_ns for p in run.rglob("*")}


def test_runs_saved_before_a_setting_existed_still_match(tmp_path):
    """A run written before eval.workers / DAgger's algo.workers existed matches a config that
    has them at the value that behaves as it did; any other value is a difference."""
    from omegaconf import OmegaConf

    from algorithms.common.run_settings import ConfigError, check_resumable

    common = {"env": {"name": "zero_noise"}, "data": {"root": "data/datasets"}}
    now = {"seed": 0, "eval": {"rollouts": 2, "horizon": 9, "workers": 1},
           "algo": {"name": "dagger", "workers": 1}, **common}
    now["data"] = {**common["data"], "max_attempts": None}
    saved = {"seed": 0, "eval": {"rollouts": 2, "horizon": 9}, "algo": {"name": "dagger"}, **common}
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(saved)))
    check_resumable(tmp_path, OmegaConf.create(now))  # no error
    now["eval"]["workers"] = 2
    with pytest.raises(ConfigError, match="differs in: eval"):
        check_resumable(tmp_path, OmegaConf.create(now))


def test_a_gail_run_saved_before_the_value_fits_subsample_reads_as_the_whole_batch(tmp_path):
    """GAIL's vf_fvp_fraction came after GAIL runs were recorded: their saved settings build
    the whole-batch value fit they trained with, and resume only with that value."""
    from omegaconf import OmegaConf

    from algorithms.common.run_settings import ConfigError, check_resumable
    from algorithms.config import algo_config, typed_config

    now = algo_config("gail")
    assert now.vf_fvp_fraction == 0.1  # the default: the reference's share
    saved = {k: v for k, v in OmegaConf.to_container(OmegaConf.structured(now)).items()
             if k != "vf_fvp_fraction"}
    assert typed_config(saved).vf_fvp_fraction == 1.0
    common = {"seed": 0, "env": {"name": "zero_noise"}, "eval": {"horizon": 9, "workers": 1},
              "data": {"root": "data/datasets", "max_attempts": None}}
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create({**common, "algo": saved})))
    check_resumable(tmp_path, OmegaConf.create({**common, "algo": {**saved, "vf_fvp_fraction": 1.0}}))
    with pytest.raises(ConfigError, match="differs in: algo"):
        check_resumable(tmp_path, OmegaConf.create({**common, "algo": {**saved, "vf_fvp_fraction": 0.1}}))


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


@pytest.mark.slow
def test_checkpoints_between_evaluations_and_a_stop_change_nothing(data, tmp_path):
    """checkpoint_every adds checkpoints inside an evaluation interval, stop_after_evals ends a
    run early: a run killed between evaluations, resumed, stopped after its first evaluation and
    continued ends exactly as one uninterrupted run."""
    args = ["algo=bc", "algo.iterations=1600", "eval.num_evals=2"]
    full = train(args + [f"hydra.run.dir={tmp_path}/full"], data)
    assert full.returncode == 0, full.stderr
    ref = json.loads((tmp_path / "full" / "results.json").read_text())
    run_dir = tmp_path / "pieces"
    proc = train(args + [f"hydra.run.dir={run_dir}", "checkpoint_every=100"], data, wait=False)
    deadline = time.time() + 240
    while not (run_dir / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    from algorithms.common import checkpoint
    state = checkpoint.load(run_dir / "checkpoint.pt")
    assert state["evaluations"] == [] and 0 < state["algo"]["step"] < 800, \
        "the kill came after the first evaluation"
    stopped = train(args + [f"hydra.run.dir={run_dir}", "checkpoint_every=100",
                            "stop_after_evals=1"], data)
    assert stopped.returncode == 0, stopped.stderr
    said = stopped.stdout + stopped.stderr
    assert "resuming" in said and "stopped after 1 of 2 evaluations" in said
    assert not (run_dir / "results.json").exists()
    rest = train(args + [f"hydra.run.dir={run_dir}"], data)
    assert rest.returncode == 0, rest.stderr
    got = json.loads((run_dir / "results.json").read_text())
    strip = lambda r: [(e["step"], e["return_mean"], e["return_se"], e["other_mode"]["returns"])  # noqa: E731
                       for e in r["evaluations"]]
    assert strip(got) == strip(ref)


@pytest.mark.slow
def test_gail_checkpointing_every_iteration_trains_the_same(data, tmp_path):
    args = ["algo=gail", "algo.iterations=4", "eval.num_evals=2"]
    runs = {}
    for name, extra in (("plain", []), ("every", ["checkpoint_every=1"])):
        r = train(args + extra + [f"hydra.run.dir={tmp_path}/{name}"], data)
        assert r.returncode == 0, r.stderr
        runs[name] = json.loads((tmp_path / name / "results.json").read_text())
    for key in ("evaluations", "collection"):
        a, b = runs["plain"][key], runs["every"][key]
        if key == "evaluations":
            a, b = ([{k: v for k, v in e.items() if "wall" not in k} for e in x] for x in (a, b))
            for e in a + b:  # what a clock measured differs; what was computed may not
                e["training"] = {k: v for k, v in e["training"].items() if "per_s" not in k}
                e["other_mode"] = {k: v for k, v in e["other_mode"].items() if k != "wall_s"}
        assert a == b


@pytest.mark.slow
def test_reproduce_checks_a_record_on_this_machine(data, tmp_path):
    run = tmp_path / "record"
    assert train([f"hydra.run.dir={run}"], data).returncode == 0
    cmd = [sys.executable, "-m", "sweeps.reproduce", str(run), "--work", str(tmp_path / "work")]
    ok = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "matches the record" in ok.stdout and "bit-identical to the record" in ok.stdout
    res = json.loads((run / "results.json").read_text())
    res["evaluations"][0]["return_mean"] += 1e-9  # a record this code did not make
    (run / "results.json").write_text(json.dumps(res))
    bad = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert bad.returncode == 1 and "differs from the record's" in bad.stdout, bad.stdout
    missing = subprocess.run([*cmd[:3], str(tmp_path / "none")], cwd=ROOT, capture_output=True,
                             text=True)
    assert missing.returncode == 2 and "results.json cannot be read" in missing.stderr
