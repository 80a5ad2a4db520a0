"""Optuna studies of the protocol's hyperparameter search: the search space written in Hydra's
sweep grammar (plus layer count x width for list-valued widths), the storage (sqlite or any RDB
URL, with heartbeats so a killed sweep's trials are failed and retried), and a study's identity
(the fixed settings it was started with). The Hydra sweeper that runs studies is
`sweeps.optuna_sweep`; `sweeps.hp_analysis` reads them back."""
from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna
from filelock import FileLock
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, Override, RangeSweep
from omegaconf import DictConfig, OmegaConf
from optuna.distributions import (BaseDistribution, CategoricalDistribution, FloatDistribution,
                                  IntDistribution)
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

log = logging.getLogger(__name__)


@contextlib.contextmanager
def quiet_heartbeats():
    """Heartbeats are Optuna's (experimental) way to find the trials of a dead process; the
    sweeper drives them with ask/tell instead of Study.optimize, which Optuna warns about."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
        warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used")
        yield

# settings that never change a trial's result: a study may continue with other values
FREE_KEYS = {"seed", "trial", "threads", "progress", "device", "logger"}


class SearchSpaceError(ValueError):
    """A search space or study setting that cannot work."""


# ------------------------------------------------------------------------ the search space
@dataclass(frozen=True)
class Width:
    """`key: [units] * layers`, searched as two parameters `key.layers` and `key.units`."""
    key: str
    layers: BaseDistribution
    units: BaseDistribution


def distribution(key: str, override: Override) -> BaseDistribution:
    """A Hydra sweep expression -> an Optuna distribution: choice(a, b) -> categorical,
    range(a, b[, step]) -> integers, interval(a, b) -> uniform, tag(log, interval(a, b)) -> log."""
    value = override.value()
    if isinstance(value, ChoiceSweep):
        choices = [Override._convert_value(v) for v in value.list]
        bad = [c for c in choices if not isinstance(c, (str, int, float, bool)) and c is not None]
        if bad:
            raise SearchSpaceError(f"{key}: choice values must be scalars (got {bad[0]!r}); search "
                                   f"list-valued widths under `widths:` as layers x units")
        return CategoricalDistribution(choices)
    if isinstance(value, RangeSweep):
        if all(isinstance(v, int) for v in (value.start, value.stop, value.step)):
            return IntDistribution(value.start, value.stop - 1, step=value.step)
        return CategoricalDistribution(list(value.range()))
    if isinstance(value, IntervalSweep):
        log_scale = "log" in value.tags
        if isinstance(value.start, int) and isinstance(value.end, int):
            return IntDistribution(value.start, value.end, log=log_scale)
        return FloatDistribution(float(value.start), float(value.end), log=log_scale)
    raise SearchSpaceError(f"{key}={override.get_value_element_as_str()} is not a search range; "
                           f"use choice(a, b, ...), range(a, b), interval(a, b) or "
                           f"tag(log, interval(a, b))")


def parse_space(params: dict, widths: dict, arguments: list[str], parser: OverridesParser):
    """(distributions by name, widths, fixed command-line overrides). A sweep expression on the
    command line adds to or replaces the configured `params`."""
    spec = {ov.get_key_element(): ov for ov in
            parser.parse_overrides([f"{k}={v}" for k, v in (params or {}).items()])}
    fixed = []
    for ov in parser.parse_overrides(arguments):
        if ov.is_sweep_override():
            spec[ov.get_key_element()] = ov
        else:
            fixed.append(f"{ov.get_key_element()}={ov.get_value_element_as_str()}")
    dists = {}
    for key, ov in spec.items():
        if ov.is_sweep_override():
            dists[key] = distribution(key, ov)
        else:  # a single value: fixed for the whole study
            fixed.append(f"{key}={ov.get_value_element_as_str()}")
    shaped = []
    for key, parts in (widths or {}).items():
        if set(parts) != {"layers", "units"}:
            raise SearchSpaceError(f"widths.{key} needs exactly `layers` and `units` "
                                   f"(got {', '.join(sorted(parts))})")
        shaped.append(Width(key, *(distribution(f"{key}.{p}", parser.parse_overrides(
            [f"{key}.{p}={parts[p]}"])[0]) for p in ("layers", "units"))))
    return dists, shaped, fixed


def as_override(value: Any) -> str:
    """A value in Hydra's override grammar."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(as_override(v) for v in value) + "]"
    return repr(value) if isinstance(value, float) else str(value)


def trial_overrides(params: dict, widths: list[Width]) -> list[str]:
    """Sampled parameters -> Hydra overrides (widths become one list override)."""
    taken = {f"{w.key}.{p}" for w in widths for p in ("layers", "units")}
    out = [f"{k}={as_override(v)}" for k, v in params.items() if k not in taken]
    for w in widths:
        out.append(f"{w.key}={as_override([params[w.key + '.units']] * params[w.key + '.layers'])}")
    return out


# ----------------------------------------------------------------------------- storage
DRIVER_HINT = ("Use sqlite:///path/to/study.db or a reachable RDB URL "
               "(postgresql+psycopg://user:pass@host:5432/db)")


def storage_url(url: str) -> str:
    """The URL SQLAlchemy is given: a plain `postgresql://` (or `postgres://`) names psycopg 3,
    the driver this project installs (`postgresql+psycopg://`), whatever SQLAlchemy's default
    driver is (2.0's is psycopg2, which is not installed). Explicit drivers are kept."""
    for plain in ("postgresql://", "postgres://"):
        if url.startswith(plain):
            return "postgresql+psycopg://" + url[len(plain):]
    return url


def redact(url: str) -> str:
    """The URL with its password masked (***), for logs, messages and summaries."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not an URL SQLAlchemy parses: nothing to hide
        return url


def storage_error(url: str, err: Exception) -> SearchSpaceError:
    hint = DRIVER_HINT
    if isinstance(err, ModuleNotFoundError) or "No module named" in str(err):
        hint = (f"The URL's database driver is not installed; for PostgreSQL use "
                f"postgresql+psycopg://... (psycopg 3, installed with this project). {hint}")
    text = str(err)
    if url != redact(url):
        text = text.replace(url, redact(url)).replace(storage_url(url), redact(storage_url(url)))
    return SearchSpaceError(f"cannot open the Optuna storage hydra.sweeper.storage="
                            f"{redact(url)!r}: {type(err).__name__}: {text}. {hint}")


def engine_kwargs(url: str) -> dict | None:
    """sqlite: wait for a busy database; PostgreSQL: test pooled connections before use (a
    trial can run for hours, and servers or firewalls drop idle connections)."""
    if url.startswith("sqlite"):
        return {"connect_args": {"timeout": 60}}
    if storage_url(url).startswith("postgresql"):
        return {"pool_pre_ping": True}
    return None


def open_storage(url: str, heartbeat_s: int, grace_s: int, max_retry: int) -> RDBStorage:
    """An RDB storage with heartbeats; sqlite files get their folder made. An URL that cannot be
    opened is an error naming it (the file, if any, is left as it was)."""
    if url.startswith("sqlite:///"):
        path = Path(url[len("sqlite:///"):])
        if path.exists() and path.stat().st_size and path.read_bytes()[:16] != b"SQLite format 3\x00":
            raise SearchSpaceError(f"hydra.sweeper.storage={url}: {path} is not an SQLite "
                                   f"database; point the storage at another file")
        path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with quiet_heartbeats():
            return RDBStorage(
                storage_url(url),
                engine_kwargs=engine_kwargs(url),
                heartbeat_interval=heartbeat_s, grace_period=grace_s,
                heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry))
    except Exception as err:  # sqlalchemy / driver errors: bad scheme, host, credentials
        raise storage_error(url, err) from err


def lock_path(url: str, study: str) -> Path:
    """The file lock of a storage without a server-side lock (see `StudyLock`)."""
    if url.startswith("sqlite:///"):
        return Path(url[len("sqlite:///"):] + ".lock")
    # another server without one: a lock for this machine's workers, outside any checkout
    folder = Path(tempfile.gettempdir()) / "bimanual-optuna-locks"
    folder.mkdir(exist_ok=True)
    return folder / f"{study}-{hashlib.sha1(f'{url}|{study}'.encode()).hexdigest()[:12]}.lock"


class StudyLock:
    """Serialises opening the storage and asking for trials among the workers of one study, so
    that together they never start more than `n_trials` (counting, then asking, is not atomic
    in Optuna). PostgreSQL: a server-side advisory lock (`pg_advisory_lock` on a connection of
    its own, keyed by the study name), which holds across machines and is released by the
    server when a worker dies. Other storages: a file lock (`lock_path`): sqlite beside the
    database; other RDBs (MySQL, ...) only among the workers of one machine."""

    def __init__(self, url: str, study: str):
        self.url, self.study = url, study
        self.server = storage_url(url).startswith("postgresql")
        digest = hashlib.sha256(f"bimanual-optuna:{study}".encode()).digest()
        self.key = int.from_bytes(digest[:8], "big", signed=True)
        self.file = None if self.server else FileLock(str(lock_path(url, study)))
        self.engine = self.conn = None

    def __enter__(self) -> "StudyLock":
        if self.file is not None:
            Path(self.file.lock_file).parent.mkdir(parents=True, exist_ok=True)
            self.file.acquire()
            return self
        import sqlalchemy
        from sqlalchemy.pool import NullPool
        try:
            if self.engine is None:
                self.engine = sqlalchemy.create_engine(storage_url(self.url), poolclass=NullPool)
            conn = self.engine.connect()
        except Exception as err:
            raise storage_error(self.url, err) from err
        try:  # waits while another worker, on any machine, holds it
            conn.execute(sqlalchemy.text("SELECT pg_advisory_lock(:k)"), {"k": self.key})
        except BaseException:
            conn.close()
            raise
        self.conn = conn
        return self

    def __exit__(self, *exc) -> None:
        if self.file is not None:
            self.file.release()
            return
        import sqlalchemy
        conn, self.conn = self.conn, None
        try:
            conn.execute(sqlalchemy.text("SELECT pg_advisory_unlock(:k)"), {"k": self.key})
        except Exception:  # a broken connection: its session, and so the lock, is gone anyway
            pass
        finally:
            conn.close()  # ending the session releases the lock in any case


def make_sampler(cfg, offset: int = 0) -> optuna.samplers.BaseSampler:
    """`offset` (the trials the study already holds) shifts the seed, so a continued study does
    not replay the random start-up proposals of its first invocation."""
    seed = None if cfg.seed is None else int(cfg.seed) + offset
    if cfg.name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=cfg.n_startup_trials)
    if cfg.name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise SearchSpaceError(f"hydra.sweeper.sampler.name={cfg.name!r}; valid: tpe, random")


def fixed_settings(config: DictConfig, searched: set[str]) -> dict:
    """The resolved job config minus what the search varies: a study's identity."""
    job = {k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
           for k, v in config.items() if k != "hydra"}
    for key in searched:
        parts = key.lstrip("+").split(".")
        node = job
        for p in parts[:-1]:
            node = node.get(p, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(parts[-1], None)
    for key in FREE_KEYS:
        job.pop(key, None)
    return json.loads(json.dumps(job, sort_keys=True, default=str))


def differing(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += differing(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def read_study(name: str, url: str) -> list:
    """The completed trials of an existing study (nothing is created or changed)."""
    if url.startswith("sqlite:///") and not Path(url[len("sqlite:///"):]).exists():
        raise SearchSpaceError(f"no study database at {url[len('sqlite:///'):]}; run "
                               f"`python train.py -m hparams_search=<algo>` or pass storage=<url>")
    url = storage_url(url)
    try:
        names = optuna.get_all_study_names(storage=url)
    except Exception as err:
        raise SearchSpaceError(f"cannot read the Optuna storage {redact(url)!r}: "
                               f"{type(err).__name__}: {err}") from err
    if name not in names:
        raise SearchSpaceError(f"no study {name!r} in {redact(url)}; studies there: "
                               f"{', '.join(names) or 'none'}")
    study = optuna.load_study(study_name=name, storage=url)
    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
