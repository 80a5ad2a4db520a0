"""`make dashboard` in a real headless browser (Debian's chromium): TensorBoard shows the runs,
optuna-dashboard the study; every server it started stops with it."""
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

from helpers import ROOT, copy_smoke_data, train

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FAST = ["algo.iterations=100", "eval.num_evals=1", "eval.rollouts=1", "eval.horizon=60"]


@pytest.fixture(scope="module")
def logged(smoke_data, tmp_path_factory):
    """Two tiny runs logged to TensorBoard and one tiny study."""
    tmp = tmp_path_factory.mktemp("dash")
    copy_smoke_data(smoke_data, tmp / "data")
    r = train(["-m", "algo=bc", "seed=0,1", "logger.backends=[csv,tensorboard]", *FAST,
               f"hydra.sweep.dir={tmp}/runs"], tmp / "data")
    assert r.returncode == 0, r.stdout + r.stderr
    r = train(["-m", "hparams_search=bc", "hydra.sweeper.n_trials=1", *FAST,
               f"hydra.sweeper.storage=sqlite:///{tmp}/optuna/bc_zero_noise.db",
               f"hydra.sweep.dir={tmp}/optuna/bc_zero_noise"], tmp / "data")
    assert r.returncode == 0, r.stdout + r.stderr
    return tmp


def start(*args):
    proc = subprocess.Popen([sys.executable, "-m", "sweeps.dashboard", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "HYDRA_FULL_ERROR": "1"})
    lines = []
    for line in proc.stdout:
        lines.append(line.strip())
        if "Ctrl-C" in line:
            break
    if proc.poll() is not None or "Ctrl-C" not in " ".join(lines):
        lines += [line.strip() for line in proc.stdout]  # the whole error, traceback included
    return proc, lines


def rendered(url: str) -> str:
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-proxy-server",
                           "--virtual-time-budget=20000", "--dump-dom", url],
                          capture_output=True, text=True, timeout=120).stdout


def listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (`.ci/run` installs it)")
def test_dashboard_shows_runs_and_study_in_a_browser(logged):
    with socket.socket() as busy:  # a port in use is replaced, and the output says so
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        proc, lines = start(f"runs={logged}/runs", f"optuna={logged}/optuna", f"port={taken}",
                            "optuna_port=0", f"report={logged}/none")
        try:
            urls = dict(line.split(": ", 1) for line in lines if ": http" in line)
            assert proc.poll() is None, "\n".join(lines)
            assert f"port {taken} is in use" in " ".join(lines)
            board = rendered(urls["TensorBoard"])
            for seed in (0, 1):
                assert f"bc-zero_noise-demos2-seed{seed}" in board
            study = rendered(urls["Optuna study bc_zero_noise"] + "dashboard")
            assert "bc_zero_noise" in study
            ports = [int(u.rstrip("/").rsplit(":", 1)[1]) for u in urls.values()]
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=120)
    deadline = time.time() + 20
    while any(listening(p) for p in ports) and time.time() < deadline:
        time.sleep(0.2)
    assert not any(listening(p) for p in ports), "a server outlived the dashboard"


@pytest.mark.slow
def test_dashboard_without_runs_is_a_clear_error(tmp_path):
    proc, lines = start(f"runs={tmp_path}/nothing")
    proc.wait(timeout=30)
    assert proc.returncode == 2 and any("no run folder" in line for line in lines)


@pytest.mark.slow
def test_runs_record_scalars_and_their_hparams(logged):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (folder,) = {p.parent for p in (logged / "runs").rglob("*seed0*/tensorboard/*/events*")} or {None}
    acc = EventAccumulator(str(folder))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/loss", "eval/return_mean", "eval/success_rate", "eval/return_se",
            "eval/env_steps", "eval/wall_s", "hparam/best_return", "hparam/best_success"} <= tags
    from omegaconf import OmegaConf
    from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData

    plugin = acc.PluginTagToContent("hparams")  # the HParams table's record of this run
    start = HParamsPluginData.FromString(plugin["_hparams_/session_start_info"])
    hp = start.session_start_info.hparams
    cfg = OmegaConf.load(folder.parents[1] / "config.yaml")  # the run's own settings
    assert hp["algo"].string_value == "bc" and hp["env"].string_value == "zero_noise"
    assert hp["seed"].number_value == cfg.seed == 0 and hp["demos"].number_value == cfg.demos
    assert hp["algo.lr"].number_value == pytest.approx(cfg.algo.lr)
    assert hp["algo.batch_size"].number_value == cfg.algo.batch_size


def test_missing_server_program_is_a_clear_error(tmp_path):
    from omegaconf import OmegaConf

    from sweeps.dashboard import Dashboard, DashboardError

    board = Dashboard(OmegaConf.create({"host": "127.0.0.1", "start_timeout_s": 5}))
    with pytest.raises(DashboardError, match="not installed: run `make install`"):
        board.serve("Optuna study x", [str(tmp_path / "optuna-dashboard"), "sqlite:///x.db"], 0)
    assert board.procs == []  # nothing was started
