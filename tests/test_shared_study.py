"""One Optuna study shared by several sweep workers through PostgreSQL (what a cluster uses):
a throwaway PostgreSQL server is started for the module (Debian's `postgresql` package; the
tests are skipped without it), on 127.0.0.1 only, and stopped at the end. Two workers race to
the study's target while one of them is killed mid-trial: the study ends with exactly
n_trials completed trials, one per run directory, and the killed trial failed and retried from
its checkpoint. The workers share no file lock: only the server's lock keeps the counts, as for
workers on different machines."""
from __future__ import annotations

import glob
import json
import os
import pwd
import re
import secrets
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import optuna
import pytest

from helpers import copy_smoke_data, train
from sweeps.study import SearchSpaceError, StudyLock, open_storage, quiet_heartbeats, storage_url

STUDY = "bc_zero_noise"  # hparams_search=bc on the default env
# long enough that a trial is killed between its first checkpoint and its end
ARGS = ["algo.iterations=1200", "eval.num_evals=4", "eval.rollouts=1", "eval.horizon=60",
        "progress=false", "hydra.sweeper.heartbeat_s=1", "hydra.sweeper.grace_s=4"]
GRACE_S = 4


def pg_bin() -> Path | None:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"),
                   key=lambda p: int(Path(p).parts[-3]) if Path(p).parts[-3].isdigit() else 0)
    if found:
        return Path(found[-1]).parent
    initdb = shutil.which("initdb")
    return Path(initdb).parent if initdb and shutil.which("pg_ctl") else None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """A PostgreSQL cluster in a temporary folder (run as `postgres` when we are root, since
    the server refuses to run as root), password-protected, listening on 127.0.0.1 only."""

    def __init__(self, bindir: Path):
        self.bin, self.port = bindir, free_port()
        self.password = secrets.token_hex(8)
        self.dir = Path(tempfile.mkdtemp(prefix="pg-shared-study-"))
        self.as_user: list[str] = []
        if os.geteuid() == 0:
            try:
                user = pwd.getpwnam("postgres")
            except KeyError:
                shutil.rmtree(self.dir)
                pytest.skip("running as root and there is no `postgres` user to run PostgreSQL")
            os.chown(self.dir, user.pw_uid, user.pw_gid)
            self.as_user = ["runuser", "-u", "postgres", "--"]
        (self.dir / "pw").write_text(self.password)
        if self.as_user:
            os.chown(self.dir / "pw", pwd.getpwnam("postgres").pw_uid, -1)
        self.data = self.dir / "data"

    def run(self, tool: str, *args: str, timeout: int = 120):
        r = subprocess.run([*self.as_user, str(self.bin / tool), *args], capture_output=True,
                           text=True, timeout=timeout)
        assert r.returncode == 0, f"{tool} failed:\n{r.stdout}\n{r.stderr}\n{self.log()}"
        return r

    def log(self) -> str:
        log = self.dir / "log"
        return log.read_text()[-3000:] if log.exists() else ""

    def start(self) -> None:
        self.run("initdb", "-D", str(self.data), "-U", "postgres", "-A", "scram-sha-256",
                 f"--pwfile={self.dir / 'pw'}", "-E", "UTF8", "--locale=C", "--no-sync")
        opts = (f"-k {self.dir} -p {self.port} -c listen_addresses=127.0.0.1 -c fsync=off "
                f"-c synchronous_commit=off -c full_page_writes=off")
        self.run("pg_ctl", "-D", str(self.data), "-l", str(self.dir / "log"), "-w", "-t", "60",
                 "-o", opts, "start")

    def stop(self) -> None:
        if (self.data / "postmaster.pid").exists():
            subprocess.run([*self.as_user, str(self.bin / "pg_ctl"), "-D", str(self.data), "-w",
                            "-m", "fast", "stop"], capture_output=True, timeout=60)
        shutil.rmtree(self.dir, ignore_errors=True)

    def url(self, db: str, scheme: str = "postgresql+psycopg") -> str:
        return f"{scheme}://postgres:{self.password}@127.0.0.1:{self.port}/{db}"

    def create_db(self, name: str) -> str:
        import psycopg

        with psycopg.connect(self.url("postgres", "postgresql"), autocommit=True) as con:
            con.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)


@pytest.fixture(scope="module")
def pg():
    bindir = pg_bin()
    if bindir is None:
        pytest.skip("PostgreSQL server binaries (initdb, pg_ctl) not found: apt-get install "
                    "postgresql (.ci/run does)")
    server = Server(bindir)
    try:
        server.start()
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="module")
def data(smoke_data, tmp_path_factory):
    return copy_smoke_data(smoke_data, tmp_path_factory.mktemp("shared-data"))


class Worker:
    """One sweep (`train.py -m hparams_search=bc`) whose output is read as it comes."""

    def __init__(self, url, sweep_dir, data, trials):
        self.proc = train(["-m", "hparams_search=bc", f"hydra.sweeper.storage={url}",
                           f"hydra.sweeper.n_trials={trials}", f"hydra.sweep.dir={sweep_dir}",
                           *ARGS], data, wait=False)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout),
                                       daemon=True)
        self.reader.start()

    def slots(self) -> list[int]:
        """The run directories (trial<slot>) this worker launched, in order."""
        return [int(m.group(1)) for line in list(self.lines)
                if "HYDRA" in line and (m := re.search(r" trial=(\d+) seed=", line))]

    def finish(self, timeout=300) -> str:
        self.proc.wait(timeout=timeout)
        self.reader.join(timeout=10)
        return "".join(self.lines)


def test_plain_postgresql_url_uses_psycopg3_and_the_lock_counts_across_connections(pg):
    """Plain `postgresql://` opens with psycopg 3; workers that share nothing but the server
    (no file lock, as on different machines) never start more than the target together."""
    url = pg.create_db("lock")
    plain = url.replace("postgresql+psycopg://", "postgresql://")
    assert storage_url(plain) == url and storage_url("postgres://x/y") == "postgresql+psycopg://x/y"
    storage = open_storage(plain, heartbeat_s=1, grace_s=2, max_retry=1)
    assert storage.engine.dialect.driver == "psycopg"
    with pytest.raises(SearchSpaceError, match=r"postgresql\+psycopg://") as err:  # not installed
        open_storage(url.replace("+psycopg", "+psycopg2"), 1, 2, 1)
    assert pg.password not in str(err.value)  # messages show the URL with its password masked
    target, errors = 6, []

    def worker():
        try:  # each worker: its own engines and connections, like another machine
            lock = StudyLock(plain, "race")
            assert lock.file is None  # the lock is the server's, not a file on this machine
            with lock:
                study = optuna.create_study(study_name="race", load_if_exists=True,
                                            storage=open_storage(plain, 1, 2, 1))
            while True:
                with lock:
                    states = [t.state for t in study.get_trials(deepcopy=False)]
                    if len(states) >= target:
                        return
                    with quiet_heartbeats():
                        trial = study.ask()
                time.sleep(0.05)  # the "training"
                study.tell(trial, 1.0)
        except Exception as err:  # pragma: no cover - reported below
            errors.append(err)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors
    trials = optuna.load_study(study_name="race", storage=url).trials
    assert [t.state.name for t in trials] == ["COMPLETE"] * target
    assert sorted(t.number for t in trials) == list(range(target))


@pytest.mark.slow
def test_two_workers_share_a_study_and_a_killed_workers_trial_is_retried(pg, data, tmp_path):
    url, trials = pg.create_db("shared"), 3
    sweep = tmp_path / "sweep"  # one sweep dir for all workers (on a cluster: a shared folder)
    a, b = (Worker(url, sweep, data, trials) for _ in range(2))
    # kill worker a between its trial's first checkpoint and its end
    deadline, killed = time.time() + 180, None
    while killed is None and time.time() < deadline and a.proc.poll() is None:
        slots = a.slots()
        if slots and (sweep / f"trial{slots[-1]}" / "checkpoint.pt").exists():
            a.proc.send_signal(signal.SIGKILL)
            killed = slots[-1]
        time.sleep(0.05)
    out_a = a.finish()
    assert killed is not None, "worker a never checkpointed a trial:\n" + out_a[-3000:]
    killed_at = time.time()
    run_dir = sweep / f"trial{killed}"
    assert not (run_dir / "results.json").exists(), "finished before the kill"
    study = optuna.load_study(study_name=STUDY, storage=url)
    [victim] = [t for t in study.trials if t.user_attrs.get("run_dir") == str(run_dir)]
    assert victim.state.name == "RUNNING"  # until its heartbeat has been silent for grace_s

    out_b = b.finish()  # the other worker goes on (and retries the trial once it is stale)
    assert b.proc.returncode == 0, out_b[-5000:]
    time.sleep(max(0.0, killed_at + GRACE_S + 1 - time.time()))
    rerun = Worker(url, sweep, data, trials)  # the same command again: completes or does nothing
    out_c = rerun.finish()
    assert rerun.proc.returncode == 0, out_c[-5000:]

    all_trials = optuna.load_study(study_name=STUDY, storage=url).trials
    done = [t for t in all_trials if t.state.name == "COMPLETE"]
    assert len(done) == trials, [(t.number, t.state.name) for t in all_trials]
    assert sorted(t.state.name for t in all_trials) == ["COMPLETE"] * trials + ["FAIL"]
    dirs = [t.user_attrs["run_dir"] for t in done]
    assert len(set(dirs)) == trials  # one completed trial per run directory: none doubled
    for t in done:  # each a finished run whose stored result is the trial's value
        run = Path(t.user_attrs["run_dir"])
        res = json.loads((run / "results.json").read_text())
        assert res["study"] == STUDY and run.name == f"trial{res['trial']}"
        assert res["seed"] == t.user_attrs["seed"]
        assert t.value == pytest.approx(res["best"]["return_mean"])
    [failed] = [t for t in all_trials if t.state.name == "FAIL"]
    assert failed.number == victim.number
    assert "failure" not in failed.user_attrs  # failed as stale (killed), not as a crash
    [retry] = [t for t in done if t.system_attrs.get("failed_trial") == victim.number]
    assert retry.params == victim.params and retry.user_attrs["run_dir"] == str(run_dir)
    assert "resuming" in out_b + out_c  # the retry continued the killed run's checkpoint
    assert not [t for t in all_trials if t.state.name in ("RUNNING", "WAITING")]
    summary = (sweep / "optimization_results.yaml").read_text()
    assert f"complete: {trials}" in summary and pg.password not in summary + out_b + out_c
