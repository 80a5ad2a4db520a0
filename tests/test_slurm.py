"""`hydra/launcher=slurm` for real, minus the scheduler. The per-algorithm resources compose from
`conf/train/hydra/launcher/slurm.yaml`; the Slurm launcher writes its sbatch file (a fake `sbatch`
keeps it); sweeps run through the same config and hydra-submitit-launcher code path with
submitit's local executor in place of sbatch (`LocalSlurmLauncher`,
hydra_plugins/bimanual_launcher/). A preempted job (USR2, as Slurm sends it) is checkpointed by
the launcher, requeued as the same job and resumes its run from checkpoint.pt."""
import contextlib
import json
import os
import signal
import time
from pathlib import Path

import pytest

from helpers import ROOT, copy_smoke_data, train

FAST = ["algo.iterations=100", "eval.num_evals=1", "eval.rollouts=1", "eval.horizon=60"]
LOCAL = ["hydra/launcher=slurm",
         "hydra.launcher._target_=hydra_plugins.bimanual_launcher.launcher.LocalSlurmLauncher",
         "hydra.launcher.partition=nowhere", "hydra.launcher.qos=high"]  # Slurm-only: ignored


@pytest.fixture(scope="module")
def data(smoke_data, tmp_path_factory):
    return copy_smoke_data(smoke_data, tmp_path_factory.mktemp("slurm-data"))


@contextlib.contextmanager
def composing():
    """`compose(*overrides)` -> the composed config (with `hydra`) and its launcher, set up."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import HydraContext
    from hydra.utils import instantiate

    def launcher(*overrides):
        cfg = compose("config", overrides=["hydra/launcher=slurm", *overrides],
                      return_hydra_config=True)
        lc = instantiate(cfg.hydra.launcher)
        lc.setup(hydra_context=HydraContext(GlobalHydra.instance().config_loader(), None),
                 task_function=None, config=cfg)
        return cfg.hydra.launcher, lc

    with initialize_config_dir(config_dir=str(ROOT / "conf" / "train"), version_base=None):
        yield launcher


def job_logs(sweep: Path) -> str:
    """Everything the jobs wrote (submitit's stdout/stderr files, appended to by a requeue)."""
    return "".join(p.read_text(errors="replace") for p in sorted(sweep.glob(".submitit/*/*_log.*")))


def job_processes(sweep: Path) -> list[int]:
    """Pids of the submitit job processes working for this sweep (their folder is under it)."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
        except (OSError, ValueError):
            continue
        if b"submitit.core._submit" in cmd and any(str(sweep).encode() in c for c in cmd):
            pids.append(int(proc.name))
    return pids


def test_resources_per_algorithm_and_overrides_win():
    want = {"bc": (8, None, 240, "cpu"), "dagger": (16, None, 3600, "cpu"),
            "gail": (16, None, 4320, "cpu"), "ibc": (8, 1, 3600, "gpu"),
            "diffusion": (8, 1, 240, "gpu"), "act": (8, 1, 3600, "gpu")}
    with composing() as launcher:
        for algo, (cpus, gpus, minutes, kind) in want.items():
            lc, _ = launcher(f"algo={algo}", "hydra.launcher.partitions.cpu=c",
                             "hydra.launcher.partitions.gpu=g")
            assert (lc.cpus_per_task, lc.gpus_per_node, lc.timeout_min) == (cpus, gpus, minutes)
            assert lc.partition == {"cpu": "c", "gpu": "g"}[kind]
        lc, _ = launcher("algo=ibc", "hydra.launcher.partition=big",
                         "hydra.launcher.timeout_min=30", "hydra.launcher.gpus_per_node=2")
        assert (lc.partition, lc.timeout_min, lc.gpus_per_node, lc.cpus_per_task) == \
            ("big", 30, 2, 8)
        assert launcher("algo=bc")[0].partition is None  # the cluster's default partition


@pytest.mark.slow
def test_a_sweep_over_algorithms_with_different_resources_is_refused():
    """One job array has one resource request, the base config's (`algo=bc` by default): a
    sweep whose jobs need another is refused before any starts, unless the command line sets
    the differing keys for all of them."""
    jobs = [["algo=bc", "seed=0"], ["algo=ibc", "seed=0"], ["algo=bc", "seed=1"]]
    with composing() as launcher:
        with pytest.raises(ValueError, match="need other resources"):
            launcher()[1].check_one_request(jobs)
        launcher()[1].check_one_request([j for j in jobs if "algo=bc" in j])
        launcher("algo=ibc")[1].check_one_request([["algo=ibc", "seed=3"]])
        same = ["hydra.launcher.cpus_per_task=16", "hydra.launcher.timeout_min=4320"]
        with pytest.raises(ValueError, match="algo=bc"):  # the jobs agree, the array would not
            launcher(same[1])[1].check_one_request([["algo=dagger"], ["algo=gail"]])
        launcher(*same)[1].check_one_request([["algo=dagger"], ["algo=gail"]])
        launcher(*same, "hydra.launcher.gpus_per_node=1")[1].check_one_request(jobs)


def test_the_sbatch_file_of_a_sweep(tmp_path, monkeypatch):
    """The real Slurm launcher up to sbatch: a fake `sbatch` keeps the array's batch file."""
    import submitit

    tools = {"srun": "", "sbatch": f'cp "$1" {tmp_path}/job.sh\necho "Submitted batch job 42"'}
    for tool, body in tools.items():
        (tmp_path / tool).write_text(f"#!/bin/sh\n{body}\n")
        (tmp_path / tool).chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}:{os.environ['PATH']}")
    monkeypatch.setattr(submitit.core.core.Job, "results", lambda job: ["not run here"])
    with composing() as launcher:
        _, lc = launcher("algo=ibc", "hydra.launcher.partitions.gpu=a100",
                         f"hydra.sweep.dir={tmp_path}/sweep")
        jobs = [["algo=ibc", "seed=0"], ["algo=ibc", "seed=1"]]
        assert lc.launch(jobs, 0) == ["not run here"] * 2
    sbatch = (tmp_path / "job.sh").read_text()
    for flag in ("--array=0-1%2", "--cpus-per-task=8", "--gpus-per-node=1", "--time=3600",
                 "--partition=a100", "--signal=USR2@300", "--mem=16GB"):
        assert f"#SBATCH {flag}\n" in sbatch, sbatch


@pytest.mark.slow
def test_sweep_through_the_slurm_launcher(data, tmp_path):
    sweep = tmp_path / "sweep"
    r = train(["-m", "algo=bc", "seed=0,1", *LOCAL, *FAST, f"hydra.sweep.dir={sweep}"], data)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Submitit 'local' sweep output dir" in r.stdout + r.stderr
    results = [json.loads(p.read_text()) for p in sorted(sweep.rglob("results.json"))]
    assert [(res["algorithm"], res["seed"]) for res in results] == [("bc", 0), ("bc", 1)]
    assert all(len(res["evaluations"]) == 1 and res["evaluations"][0]["step"] == 100
               for res in results)
    assert job_logs(sweep).count("Job completed successfully") >= 2  # submitit ran both jobs


@pytest.mark.slow
def test_a_preempted_job_is_requeued_and_resumes_from_its_checkpoint(data, tmp_path):
    sweep = tmp_path / "sweep"
    proc = train(["-m", "algo=bc", "seed=0", *LOCAL, "algo.iterations=400", "eval.num_evals=2",
                  "eval.rollouts=1", "eval.horizon=60", f"hydra.sweep.dir={sweep}"], data,
                 wait=False)
    try:
        deadline = time.time() + 120
        while not list(sweep.rglob("checkpoint.pt")):  # the first evaluation is saved
            assert proc.poll() is None and time.time() < deadline, proc.stdout.read()
            time.sleep(0.05)
        run = next(sweep.rglob("checkpoint.pt")).parent
        pids = job_processes(sweep)
        assert len(pids) == 1 and not (run / "results.json").exists()
        os.kill(pids[0], signal.SIGUSR2)  # what Slurm sends before preempting (and timing out)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    logs = job_logs(sweep)
    assert proc.returncode == 0, out + logs
    assert "this job is preempted" in logs and "Requeued job" in logs, logs
    assert f"resuming {run} at step 200 (1 evaluations done)" in logs, logs
    assert logs.count("eval 1/2 at step 200:") == 1 and logs.count("eval 2/2 at step 400:") == 1
    res = json.loads((run / "results.json").read_text())
    assert [e["step"] for e in res["evaluations"]] == [200, 400]
    assert job_processes(sweep) == []
