"""The dashboard of logged runs: TensorBoard over the run directories (scalars and the HParams
table every run records) and optuna-dashboard over each study database, on localhost, until
Ctrl-C. The static report (`python -m sweeps.report`) is linked beside them.

    python -m sweeps.dashboard [runs=outputs/runs] [optuna=outputs/optuna] [port=6006]
    make dashboard

A port in use is replaced by a free one, and the printed URL says which.
"""
from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from http.client import HTTPException
from pathlib import Path

from bimanual import cli
from bimanual.config import CONF_ROOT
from omegaconf import DictConfig


class DashboardError(ValueError):
    """A dashboard that cannot start."""


def free_port(host: str, wanted: int) -> int:
    """`wanted` when nothing listens there, else (or for 0) a port the OS hands out."""
    with socket.socket() as s:
        try:
            s.bind((host, wanted))
        except OSError:
            s.bind((host, 0))
        return s.getsockname()[1]


# Straight to localhost: an http_proxy in the environment (a CI runner or a cluster may set
# one) must not stand between the dashboard and its own servers.
DIRECT = urllib.request.build_opener(urllib.request.ProxyHandler({}))


def wait_until_up(url: str, proc: subprocess.Popen, timeout_s: float) -> None:
    """Until `url` answers; a server still starting may refuse, reset or half-answer."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if proc.poll() is not None:
            raise DashboardError(f"{' '.join(proc.args[:3])} exited with {proc.returncode} before "
                                 f"serving {url}")
        try:
            DIRECT.open(url, timeout=2).close()
            return
        except (OSError, HTTPException):
            time.sleep(0.3)
    raise DashboardError(f"nothing answered at {url} within {timeout_s:.0f} s")


def end_with_parent() -> None:
    """In a server's process before it starts: the kernel sends it SIGTERM when the dashboard
    dies, however it dies (a SIGKILL too), so no server outlives it (Linux; elsewhere the
    dashboard's own `stop` is all there is)."""
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Dashboard:
    """The servers of one dashboard; `stop()` ends every one it started."""

    def __init__(self, cfg: DictConfig):
        self.cfg, self.procs, self.urls = cfg, [], []

    def serve(self, name: str, args: list[str], wanted: int) -> str:
        if shutil.which(args[0]) is None:
            raise DashboardError(f"{name} needs `{args[0]}`, which is not installed: run "
                                 f"`make install` (pyproject.toml pins it)")
        port = free_port(self.cfg.host, wanted)
        if wanted and port != wanted:
            print(f"port {wanted} is in use: {name} uses {port}", flush=True)
        proc = subprocess.Popen([*args, "--host", self.cfg.host, "--port", str(port)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                preexec_fn=end_with_parent)
        self.procs.append(proc)
        url = f"http://{self.cfg.host}:{port}/"
        wait_until_up(url, proc, float(self.cfg.start_timeout_s))
        self.urls.append((name, url))
        return url

    def start(self) -> list[tuple[str, str]]:
        runs, optuna_dir = Path(self.cfg.runs), Path(self.cfg.optuna)
        if not runs.is_dir():
            raise DashboardError(f"no run folder at {runs}: train first (`python train.py`) or "
                                 f"pass runs=<folder>")
        bin_dir = Path(sys.executable).parent
        self.serve("TensorBoard", [str(bin_dir / "tensorboard"), "--logdir", str(runs)],
                   int(self.cfg.port))
        for i, db in enumerate(sorted(optuna_dir.glob("*.db")) if optuna_dir.is_dir() else []):
            self.serve(f"Optuna study {db.stem}",
                       [str(bin_dir / "optuna-dashboard"), f"sqlite:///{db}"],
                       int(self.cfg.optuna_port) + i)
        report = Path(self.cfg.report) / "index.html"
        if report.exists():
            self.urls.append(("report", report.resolve().as_uri()))
        return self.urls

    def stop(self, grace_s: float = 10.0) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        deadline = time.time() + grace_s
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.time()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@cli.hydra_entry(CONF_ROOT / "dashboard", "python -m sweeps.dashboard", __doc__)
def main(cfg: DictConfig) -> None:
    board = Dashboard(cfg)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # a `kill` stops it like Ctrl-C
    signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started with it ignored
    try:
        for name, url in board.start():
            print(f"{name}: {url}", flush=True)
        if not any(n.startswith("Optuna") for n, _ in board.urls):
            print(f"(no Optuna study under {cfg.optuna})", flush=True)
        print("Ctrl-C stops the dashboard", flush=True)
        while all(p.poll() is None for p in board.procs):
            time.sleep(1)
    except DashboardError as err:
        cli.fail(str(err))
    except KeyboardInterrupt:
        pass
    finally:
        board.stop()


if __name__ == "__main__":
    main()
