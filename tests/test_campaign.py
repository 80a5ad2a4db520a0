"""sweeps.campaign: a campaign's plan (states and time left from measured runs), carried
checkpoints, and the runner continuing a campaign after it was stopped."""
import json

import pytest
import torch

from sweeps import campaign


@pytest.fixture()
def smoke_campaign(tmp_path, monkeypatch):
    """A campaign of four smoke runs of BC, its runs and records under tmp_path."""
    conf = tmp_path / "conf"
    conf.mkdir()
    (conf / "tiny.yaml").write_text(
        "experiment: smoke\n"
        f"records: {tmp_path / 'records'}\n"
        f"checkpoints: {tmp_path / 'carried'}\n"
        f"runs_root: {tmp_path / 'runs'}\n"
        "groups:\n  - {algo: [bc], env: [zero_noise], seed: [0, 1, 2, 3]}\n"
        "estimate_h: {bc: 2.0}\n")
    monkeypatch.setattr(campaign, "CAMPAIGNS", conf)
    return campaign.load_campaign("tiny")


def _evaluations(walls):
    return [{"wall_s": w, "return_mean": 0.0} for w in walls]


def test_plan_states_and_time_left_come_from_measured_runs(smoke_campaign):
    c = smoke_campaign
    jobs = c.jobs()
    campaign.resolve_run_dirs(c, jobs)
    assert [j.key for j in jobs] == [f"bc/zero_noise/seed{s}" for s in range(4)]
    assert jobs[0].run_dir == c.runs_root / "bc" / "zero_noise" / "smoke" / "demos2_seed0_smoke"
    done, partial, failed, _ = (j.run_dir for j in jobs)
    for d in (done, partial, failed):
        d.mkdir(parents=True)
    (done / "results.json").write_text(json.dumps({"evaluations": _evaluations([10, 10]),
                                                   "train_wall_s": 80.0}))
    torch.save({"evaluations": _evaluations([20]), "train_wall_s": 30.0}, partial / "checkpoint.pt")
    (failed / "failed.json").write_text(json.dumps({"error": "algo.lr=-1 must be > 0"}))
    jobs = campaign.plan(c)
    assert [j.state for j in jobs] == ["done", "partial", "failed", "not started"]
    assert jobs[0].wall_s == 100.0 and jobs[0].left_s == 0.0
    assert jobs[1].evals_done == 1 and jobs[1].evals_total == 2
    assert jobs[1].left_s == pytest.approx(50.0)  # 50 s per evaluation so far, one left
    # not started: the mean of the measured whole runs (100 s done, 100 s projected)
    assert jobs[2].left_s == pytest.approx(100.0) and jobs[3].left_s == pytest.approx(100.0)
    text = campaign.plan_text(c, jobs, 2)
    assert "1 done, 1 partial, 1 failed, 1 not started" in text
    assert "algo.lr=-1 must be > 0" in text
    assert f"about {250 / 3600:.1f} CPU-hours left" in text


def test_a_run_not_measured_takes_the_campaigns_prior(smoke_campaign):
    jobs = campaign.plan(smoke_campaign)
    assert all(j.left_s == pytest.approx(2.0 * 3600) for j in jobs)


def test_a_committed_record_counts_as_done_on_a_new_machine(smoke_campaign):
    c = smoke_campaign
    jobs = c.jobs()
    campaign.resolve_run_dirs(c, jobs)
    rec = c.records / jobs[0].run_dir.relative_to(c.runs_root)
    rec.mkdir(parents=True)
    pinned = [{"numerics": {"pinned": True}}]
    (rec / "results.json").write_text(json.dumps({"evaluations": _evaluations([1, 1]),
                                                  "train_wall_s": 2.0, "code": pinned}))
    j = campaign.plan(c)[0]
    assert j.state == "done" and j.detail == "record only" and j.wall_s == 4.0
    # a record from before the pinned CPU numerics (or one session of it unpinned) is remade
    for code in ([], [{"commit": "a"}], pinned + [{"numerics": {"pinned": False}}]):
        (rec / "results.json").write_text(json.dumps({"evaluations": _evaluations([1, 1]),
                                                      "train_wall_s": 2.0, "code": code}))
        j = campaign.plan(c)[0]
        assert j.state == "not started" and "predates pinned numerics" in j.detail


def test_checkpoints_are_carried_out_and_back(smoke_campaign):
    c = smoke_campaign
    jobs = campaign.plan(c)
    run = jobs[1].run_dir
    run.mkdir(parents=True)
    torch.save({"evaluations": _evaluations([5]), "train_wall_s": 5.0}, run / "checkpoint.pt")
    (run / "config.yaml").write_text("seed: 1\n")
    (carried,) = campaign.carry_out(c, jobs)
    assert (carried / "checkpoint.pt").read_bytes() == (run / "checkpoint.pt").read_bytes()
    # a new machine: outputs/ is gone; the plan sees the carried checkpoint, run puts it back
    import shutil

    shutil.rmtree(c.runs_root)
    j = campaign.plan(c)[1]
    assert j.state == "partial" and j.detail == "carried checkpoint"
    assert campaign.carry_in(c, j)
    assert (j.run_dir / "config.yaml").read_text() == "seed: 1\n"
    assert not campaign.carry_in(c, j)  # never over a checkpoint already there


def test_bad_campaigns_are_one_line_errors(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(campaign, "CAMPAIGNS", tmp_path)
    (tmp_path / "bad.yaml").write_text("experiment: smoke\nrecords: r\ncheckpoints: c\n"
                                       "groups:\n  - {algo: [bc], seed: [0]}\n")
    with pytest.raises(SystemExit) as e:
        campaign.main(["plan", "nope"])
    assert e.value.code == 2 and "no campaign 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        campaign.main(["plan", "bad"])
    assert "group 0 must give algo, env and seed lists" in capsys.readouterr().err
    (tmp_path / "bad.yaml").write_text("experiment: smoke\nrecords: r\ncheckpoints: c\n"
                                       "groups:\n  - {algo: [bc], env: [zero_noise], seed: [0],"
                                       " overrides: [algo.lr]}\n")
    with pytest.raises(SystemExit):
        campaign.main(["plan", "bad"])
    assert "overrides must be a list of key=value strings" in capsys.readouterr().err


def test_a_group_with_overrides_is_a_variant_in_its_own_run_directories(smoke_campaign):
    c = smoke_campaign
    c.groups = [{"algo": ["bc"], "env": ["zero_noise"], "seed": [0]},
                {"algo": ["bc"], "env": ["zero_noise"], "seed": [0],
                 "overrides": ["algo.iterations=7"], "estimate_h": 0.5}]
    jobs = campaign.plan(c)
    plain, variant = jobs
    assert variant.key == "bc/zero_noise/seed0/algo.iterations=7"
    assert "algo.iterations=7" in variant.overrides and "algo.iterations=7" in variant.run_dir.name
    assert plain.run_dir != variant.run_dir
    # the variant's prior is its group's, and the plain run's measured time is not the variant's
    plain.run_dir.mkdir(parents=True)
    (plain.run_dir / "results.json").write_text(json.dumps({"evaluations": _evaluations([1, 1]),
                                                            "train_wall_s": 8.0}))
    plain, variant = campaign.plan(c)
    assert plain.state == "done" and variant.left_s == pytest.approx(0.5 * 3600)
    assert "bc/zero_noise/seed0/algo.iterations=7" in campaign.plan_text(c, [plain, variant], 2)


def test_a_variants_command_line_parses_back_to_its_run_directory(smoke_campaign, tmp_path):
    from hydra.core.override_parser.overrides_parser import OverridesParser

    c = smoke_campaign
    c.groups = [{"algo": ["bc"], "env": ["zero_noise"], "seed": [0],
                 "overrides": ["algo.iterations=7"], "estimate_h": 0.5}]
    (variant,) = campaign.plan(c)
    odd = campaign.Job("bc", "zero_noise", 0, ["algo=bc"], run_dir=tmp_path / "it's a=b\\c'\\")
    for job in (variant, odd):
        parsed = OverridesParser.create().parse_overrides(campaign.train_command(job)[2:])
        given = {o.get_key_element(): o.value() for o in parsed}
        assert given["hydra.run.dir"] == str(job.run_dir)
        assert all(given[o.split("=", 1)[0]] is not None for o in job.overrides)


def test_the_cpu_evidence_campaign_plans():
    c = campaign.load_campaign("evidence_cpu")
    keys = [j.key for j in c.jobs()]
    assert len(keys) == len(set(keys)) == 33
    assert "gail/zero_noise/seed0/algo.iterations=1000" in keys  # GAIL's longer curve
    assert "ibc/high_noise/seed0" in keys and "ibc/high_noise/seed1" not in keys
    assert keys[:2] == ["act/zero_noise/seed0", "diffusion/zero_noise/seed0"]  # budgets measured first
    assert set(keys[:12]) == {f"{a}/{e}/seed0" for a in ("bc", "dagger", "act", "diffusion", "gail", "ibc")
                              for e in ("zero_noise", "high_noise")}


@pytest.mark.slow
def test_the_runner_finishes_a_campaign_and_a_relaunch_keeps_it(smoke_campaign):
    c = smoke_campaign
    c.groups = [{"algo": ["bc"], "env": ["zero_noise"], "seed": [0, 1]}]
    lines = []
    assert campaign.run(c, 2, say=lines.append) == 0
    jobs = campaign.plan(c)
    assert [j.state for j in jobs] == ["done", "done"]
    for j in jobs:  # each record was copied as its run ended
        rec = c.records / j.run_dir.relative_to(c.runs_root)
        assert (rec / "results.json").exists() and (rec / "policy" / "model.safetensors").exists()
    assert sum(ln.split()[1:2] == ["start"] for ln in lines) == 2
    again = []
    assert campaign.run(c, 2, say=again.append) == 0
    assert not any(" start " in ln for ln in again)  # nothing left to do


def test_a_later_run_fills_a_core_that_a_waiting_two_core_run_cannot_use():
    def job(algo, seed, cores, left_h):
        return campaign.Job(algo, "zero_noise", seed, [], cores=cores, left_s=left_h * 3600)

    act, gail = job("act", 0, 1, 1.0), job("gail", 0, 2, 0.6)
    bc, ibc = job("bc", 0, 1, 0.2), job("ibc", 0, 1, 2.5)
    running = [(act, 3600.0)]  # ACT holds one of the two cores for another hour
    # GAIL (first in order) needs both: BC, expected to end before ACT, fills the free core
    assert campaign.next_start([gail, ibc, bc], running, 2, now=0.0) == 2
    # IBC would still be running when ACT ends, and would hold GAIL back: nothing starts
    assert campaign.next_start([gail, ibc], running, 2, now=0.0) is None
    # in order as soon as the first run's cores are free; nothing when no core is
    assert campaign.next_start([gail, bc], [], 2, now=0.0) == 0
    assert campaign.next_start([bc], [(act, 3600.0), (ibc, 9000.0)], 2, now=0.0) is None
    # a run asking more cores than the campaign has waits for all of them, not forever
    assert campaign.next_start([gail, bc], [], 1, now=0.0) == 0


def test_a_run_another_process_holds_is_shown_running_and_left_to_it(smoke_campaign):
    from algorithms.common.run_settings import run_folder_lock

    c = smoke_campaign
    jobs = campaign.plan(c)
    with run_folder_lock(jobs[1].run_dir):
        again = campaign.plan(c)
        assert [j.busy for j in again] == [False, True, False, False]
        text = campaign.plan_text(c, again, 2)
        assert "bc/zero_noise/seed1" in text and " running " in text.splitlines()[3]
        assert text.splitlines()[-1].startswith("3 not started, 1 running;")
    assert not any(j.busy for j in campaign.plan(c))  # released with its holder


@pytest.mark.slow
def test_the_runner_waits_for_a_run_held_elsewhere_then_resumes_it(smoke_campaign):
    import subprocess
    import sys

    c = smoke_campaign
    c.groups = [{"algo": ["bc"], "env": ["zero_noise"], "seed": [0]}]
    job = campaign.plan(c)[0]
    holder = subprocess.Popen(  # another process holds the run folder until told to end
        [sys.executable, "-c", "import sys\n"
         "from algorithms.common.run_settings import run_folder_lock\n"
         "with run_folder_lock(sys.argv[1]):\n    print('held', flush=True)\n    sys.stdin.readline()",
         str(job.run_dir)], cwd=campaign.ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    lines = []

    def say(line):
        lines.append(line)
        if len(lines) == 1:  # the runner has planned: the holder ends now
            holder.stdin.write("\n")
            holder.stdin.flush()
    assert campaign.run(c, 2, say=say) == 0
    holder.wait(timeout=60)
    assert " running " in lines[0].splitlines()[2]  # left to its holder at first
    assert any(" start bc/zero_noise/seed0" in ln for ln in lines[1:])  # then run here
    assert campaign.plan(c)[0].state == "done"


def test_the_plan_says_when_each_run_is_expected_to_end():
    """Plan order on 2 cores: a two-core run waits for both cores, a short one fills the gap."""
    def job(algo, seed, cores, left_h, state="not started", busy=False):
        return campaign.Job(algo, "zero_noise", seed, [], cores=cores, left_s=left_h * 3600,
                            state=state, busy=busy)

    jobs = [job("act", 0, 1, 1.0, busy=True), job("ibc", 0, 1, 2.0), job("gail", 0, 2, 1.0),
            job("bc", 1, 1, 0.5), job("bc", 0, 1, 0.0, state="done"),
            job("dagger", 0, 1, 1.0, state="failed")]
    ends = {k: v / 3600 for k, v in campaign.schedule(jobs, 2).items()}
    # the failed run is tried again (as `run` does), after the two-core one in plan order
    assert ends == {"act/zero_noise/seed0": 1.0, "ibc/zero_noise/seed0": 2.0,
                    "bc/zero_noise/seed1": 1.5, "gail/zero_noise/seed0": 3.0,
                    "dagger/zero_noise/seed0": 4.0}
    assert campaign.schedule(jobs[2:3], 1) == {"gail/zero_noise/seed0": 3600.0}  # gets the one core
    text = campaign.plan_text(campaign.load_campaign("evidence_cpu"), jobs, 2)
    assert "ends in h" in text and "the last run ends in about 4.0 h" in text
