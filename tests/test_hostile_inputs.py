"""Hostile but fair inputs: every bad path, setting or damaged file gives one line naming it
and the fix, exits 2, and leaves the disk as it was (checked by a snapshot of every file's
bytes under the folders involved)."""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT, copy_smoke_data, train

ENV = dict(os.environ, WANDB_MODE="disabled", MUJOCO_GL="egl")
CHEAP_REPORT = ("bootstrap.resamples=200", "wasserstein.samples=300")  # what the checks need


def snapshot(*folders: Path) -> dict:
    """Every file and folder under `folders`, with each file's sha256."""
    out = {}
    for top in folders:
        for p in sorted(Path(top).rglob("*")) if Path(top).exists() else []:
            out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


def command(*args, timeout=300):
    return subprocess.run([sys.executable, *map(str, args)], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


def refused(r, message: str) -> None:
    """Exit 2 and one line on stderr that says `message`."""
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert r.returncode == 2, (r.returncode, r.stdout[-1500:], r.stderr[-1500:])
    assert len(lines) == 1 and message in lines[0], r.stderr[-1500:]


@pytest.fixture(scope="module")
def data(smoke_data, tmp_path_factory):
    return copy_smoke_data(smoke_data, tmp_path_factory.mktemp("hostile-data"))


@pytest.fixture(scope="module")
def run(data, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("hostile-run") / "run"
    r = train(["algo=bc", f"hydra.run.dir={run_dir}"], data)
    assert r.returncode == 0, r.stderr
    return run_dir


# ----------------------------------------------------------------------- settings
@pytest.mark.parametrize("args, message", [
    (["run_tag=x/../../../escaped"], "run_tag='x/../../../escaped' is not a label"),
    (["run_tag=" + "a" * 300], "is not a label"),
    (["algo.lr=inf"], "algo.lr=inf must be a finite number"),
    (["algo.l1=nan"], "algo.l1=nan must be a finite number"),
    (["env=high_noise", "env.noise.action.rpy_deg=inf"], "noise.action must hold finite numbers"),
    (["algo=dagger", "eval.train_horizon=0"], "eval.train_horizon=0 must be >= 1"),
])
def test_a_bad_setting_is_refused_before_anything_is_written(args, message, data, tmp_path):
    """In the default run folder (what run_tag names): nothing appears anywhere near it."""
    before = snapshot(data), names(ROOT, ROOT.parent, ROOT / "outputs" / "runs")
    refused(train(args, data), message)
    assert (snapshot(data), names(ROOT, ROOT.parent, ROOT / "outputs" / "runs")) == before


def names(*folders: Path) -> set:
    """The entries of `folders` and of their sub-folders two levels down (other jobs may
    write inside their own runs meanwhile: only new names count)."""
    return {str(p) for f in folders for pattern in ("*", "*/*", "*/*/*") for p in f.glob(pattern)
            if ".git" not in p.parts and "__pycache__" not in p.parts}


def test_a_folder_that_is_not_a_run_is_never_written_into_or_deleted(data, tmp_path):
    """A user's folder (files, a subfolder named like a log) and one holding someone's
    config.yaml: refused, every file as it was; a folder holding only another run's
    checkpoint is not adopted."""
    user = tmp_path / "user"
    (user / "archive.log" / "deep").mkdir(parents=True)
    (user / "a.log").write_text("mine")
    (user / "archive.log" / "deep" / "important.csv").write_text("data")
    before = snapshot(user)
    refused(train([f"hydra.run.dir={user}", "demos=5"], data), "is not empty and holds no run")
    assert snapshot(user) == before
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "config.yaml").write_text("model: resnet\n")
    (theirs / "notes.txt").write_text("notes")
    before = snapshot(theirs)
    refused(train([f"hydra.run.dir={theirs}"], data), "cannot be read as a run's config")
    assert {k: v for k, v in snapshot(theirs).items() if not k.endswith(("train.log", ".train.lock"))} == before


def test_a_checkpoint_without_its_config_is_not_adopted(run, data, tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    shutil.copy(run / "checkpoint.pt", foreign / "checkpoint.pt")
    before = snapshot(foreign)
    refused(train([f"hydra.run.dir={foreign}", "seed=1"], data), "without the config.yaml that made it")
    assert {k: v for k, v in snapshot(foreign).items() if not k.endswith(("train.log", ".train.lock"))} == before


def test_evaluate_writes_only_under_the_run(run, tmp_path):
    before = snapshot(run)
    refused(command(ROOT / "evaluate.py", f"run={run}", f"name={tmp_path}/abs_eval"), "is not a label")
    refused(command(ROOT / "evaluate.py", f"run={run}", "name=../../../../x"), "is not a label")
    assert snapshot(run) == before and not list(tmp_path.iterdir())


# ------------------------------------------------------------------ damaged files
def test_damaged_run_files_are_named_in_one_line(run, data, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    (bad / "config.yaml").write_text("algo: [unclosed\n")
    before = snapshot(bad)
    refused(command(ROOT / "evaluate.py", f"run={bad}"), "config.yaml cannot be read as a run's config")
    (bad / "config.yaml").write_text((run / "config.yaml").read_text())
    (bad / "checkpoint.pt").write_bytes((run / "checkpoint.pt").read_bytes()[:1000])
    (bad / "results.json").unlink()  # unfinished: a resume reads the checkpoint
    before = snapshot(bad)
    refused(train([f"hydra.run.dir={bad}"], data), "checkpoint.pt cannot be read")
    assert {k: v for k, v in snapshot(bad).items() if not k.endswith("train.log")} == \
        {k: v for k, v in before.items() if not k.endswith("train.log")}


def test_a_damaged_original_demo_file_is_one_line(run, data, tmp_path):
    own = copy_smoke_data(data, tmp_path / "data")
    demos = next((own / "orig").glob("*/train.npz"))
    blob = bytearray(demos.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    demos.write_bytes(bytes(blob))
    r = train([f"hydra.run.dir={tmp_path}/run"], own)
    refused(r, "is not a readable original-demo file")
    assert not (tmp_path / "run").exists()


def test_a_truncated_rollout_file_costs_its_run_only(run, tmp_path):
    runs = tmp_path / "runs"
    shutil.copytree(run, runs / "bc" / "good")
    shutil.copytree(run, runs / "bc" / "cut")
    res = json.loads((runs / "bc" / "cut" / "results.json").read_text())
    res["seed"] = 1  # another cell of the table, so both count
    (runs / "bc" / "cut" / "results.json").write_text(json.dumps(res))
    blob = (runs / "bc" / "cut" / "best_rollouts.npz").read_bytes()
    (runs / "bc" / "cut" / "best_rollouts.npz").write_bytes(blob[: len(blob) // 2])
    before = snapshot(runs)
    r = command("-m", "sweeps.report", *CHEAP_REPORT, f"runs={runs}", f"out={tmp_path}/report")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "cut/best_rollouts.npz does not read" in r.stderr
    r = command("-m", "sweeps.records", runs, tmp_path / "records")
    assert r.returncode == 2 and "cut/best_rollouts.npz does not read" in r.stderr
    assert (tmp_path / "records" / "bc" / "good" / "results.json").exists()
    assert not (tmp_path / "records" / "bc" / "cut").exists()  # no half record
    assert snapshot(runs) == before


# --------------------------------------------------------------- folders of tools
def test_tools_replace_only_folders_they_made(run, tmp_path):
    site = tmp_path / "site"
    (site / "sub").mkdir(parents=True)
    (site / "index.html").write_text("<p>someone's site</p>")
    (site / "sub" / "data.csv").write_text("1,2")
    before = snapshot(site)
    refused(command("-m", "sweeps.report", f"runs={run.parent}", f"out={site}"),
            "did not write")
    assert snapshot(site) == before
    report = tmp_path / "report"  # its own report is replaced, over and over
    for _ in range(2):
        r = command("-m", "sweeps.report", *CHEAP_REPORT, f"runs={run.parent}", f"out={report}")
        assert r.returncode == 0, r.stderr[-2000:]
    assert (report / "index.html").exists()


def test_a_campaign_whose_folders_overlap_is_refused(tmp_path, monkeypatch):
    from sweeps import campaign

    monkeypatch.setattr(campaign, "CAMPAIGNS", tmp_path)
    (tmp_path / "same.yaml").write_text(
        "experiment: smoke\nrecords: results/x\ncheckpoints: results/x\n"
        "groups: [{algo: [bc], env: [zero_noise], seed: [0]}]\n")
    with pytest.raises(campaign.CampaignError, match="overlap"):
        campaign.load_campaign("same")
    with pytest.raises(campaign.CampaignError, match="is not a campaign name"):
        campaign.load_campaign("../../outside")


def test_a_campaign_plan_names_a_damaged_run_and_goes_on(tmp_path, monkeypatch):
    from sweeps import campaign

    monkeypatch.setattr(campaign, "CAMPAIGNS", tmp_path)
    (tmp_path / "two.yaml").write_text(
        f"experiment: smoke\nrecords: {tmp_path}/rec\ncheckpoints: {tmp_path}/ck\n"
        f"runs_root: {tmp_path}/runs\ngroups: [{{algo: [bc], env: [zero_noise], seed: [0, 1]}}]\n")
    c = campaign.load_campaign("two")
    jobs = campaign.plan(c)
    jobs[0].run_dir.mkdir(parents=True)
    (jobs[0].run_dir / "results.json").write_text('{"evaluations": [')
    jobs = campaign.plan(c)
    assert jobs[0].state == "failed" and "results.json" in jobs[0].detail
    assert jobs[1].state == "not started"


# ------------------------------------------------------------------ no leftovers
def test_the_next_owner_sweeps_temporaries_a_killed_job_left(run, data, tmp_path):
    from bimanual.files import temp_path

    dead = subprocess.Popen(["true"])
    dead.wait()
    left = tmp_path / "run"
    shutil.copytree(run, left)
    (left / "results.json").unlink()
    stale = [left / f".checkpoint.pt.tmp-{dead.pid}-0badc0de.pt",
             left / f".policy.tmp-{dead.pid}-0badc0de"]
    stale[0].write_bytes(b"half")
    stale[1].mkdir()
    live = temp_path(left / "checkpoint.pt")  # this process is alive: kept
    live.write_bytes(b"mine")
    r = train([f"hydra.run.dir={left}"], data)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not any(p.exists() for p in stale) and live.exists()


def test_logs_are_cut_back_to_the_checkpoint_on_resume(tmp_path):
    from algorithms.common.loggers import cut_csv_logs

    log = tmp_path / "logs" / "bc" / "scalars" / "train" / "loss.csv"
    log.parent.mkdir(parents=True)
    log.write_text("50,1.0\n100,0.5\n150,0.4\n200,0.3\n")
    assert cut_csv_logs(tmp_path, 100) == 2
    assert log.read_text() == "50,1.0\n100,0.5\n"


def test_video_checks_its_settings_before_rolling_out(run, tmp_path):
    out = tmp_path / "v"
    refused(command(ROOT / "video.py", f"run={run}", "camera=nope", "max_steps=20", f"out={out}"),
            "camera='nope' is not a camera of the scene; valid: front, pegs")
    refused(command(ROOT / "video.py", f"run={run}", "every=1000", "max_steps=20", f"out={out}"),
            "every=1000 is more than the 20 steps")
    assert not out.exists()


def test_a_dataset_whose_metadata_was_edited_is_refused(data, tmp_path):
    own = copy_smoke_data(data, tmp_path / "data")
    meta = next((own / "ds").rglob("train/meta.json"))
    m = json.loads(meta.read_text())
    m["lengths"] = [m["lengths"][0] - 40, m["lengths"][1] + 40] + m["lengths"][2:]
    meta.write_text(json.dumps(m))
    r = train([f"hydra.run.dir={tmp_path}/run", "demos=1"], own)
    assert r.returncode == 2 and "meta.json" in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "run").exists()


def test_a_campaign_plan_never_runs_code_from_a_carried_checkpoint(tmp_path, monkeypatch):
    import torch

    from sweeps import campaign

    class Payload:
        def __reduce__(self):
            return os.mkdir, (str(tmp_path / "marker"),)

    monkeypatch.setattr(campaign, "CAMPAIGNS", tmp_path)
    (tmp_path / "one.yaml").write_text(
        f"experiment: smoke\nrecords: {tmp_path}/rec\ncheckpoints: {tmp_path}/ck\n"
        f"runs_root: {tmp_path}/runs\ngroups: [{{algo: [bc], env: [zero_noise], seed: [0]}}]\n")
    c = campaign.load_campaign("one")
    job = campaign.plan(c)[0]
    carried = c.checkpoints / job.run_dir.relative_to(c.runs_root)
    carried.mkdir(parents=True)
    torch.save({"evaluations": [Payload()], "train_wall_s": 0.0}, carried / "checkpoint.pt")
    job = campaign.plan(c)[0]
    assert job.state == "failed" and "holds more than data" in job.detail
    assert not (tmp_path / "marker").exists()


@pytest.mark.slow
def test_the_dashboards_servers_end_when_it_is_killed(tmp_path):
    import signal
    import time

    (tmp_path / "runs").mkdir()
    board = subprocess.Popen([sys.executable, "-m", "sweeps.dashboard", f"runs={tmp_path}/runs",
                              f"optuna={tmp_path}/optuna", f"report={tmp_path}/out", "port=0"],
                             cwd=ROOT, env=ENV, stdout=subprocess.PIPE, text=True)
    try:
        line = board.stdout.readline()  # "TensorBoard: http://..." once it answers
        assert line.startswith("TensorBoard:"), line
        children = [int(p) for p in subprocess.run(["pgrep", "-P", str(board.pid)],
                                                   capture_output=True, text=True).stdout.split()]
        assert children
    finally:
        board.send_signal(signal.SIGKILL)
        board.wait()
    deadline = time.time() + 20
    while time.time() < deadline and any(os.path.exists(f"/proc/{p}") and
                                         open(f"/proc/{p}/stat").read().split()[2] != "Z"
                                         for p in children):
        time.sleep(0.5)
    assert not any(os.path.exists(f"/proc/{p}") and open(f"/proc/{p}/stat").read().split()[2] != "Z"
                   for p in children)
