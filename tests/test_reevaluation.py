"""evaluate.py on train.py's runs: exact re-evaluation elsewhere, without the data, on other starts,
with other rollout counts, and what it says when a stored evaluation does not reproduce."""
import json
import re
import shutil
import subprocess
import sys

import pytest

from bimanual import provenance
from helpers import ROOT, train
from train_runs import check_results, evaluate, same_code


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
    assert same_code(state["code"], provenance.code_version())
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
