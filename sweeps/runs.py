"""Finding and loading the logged runs of `train.py` (read-only).

A run directory is recognised by what `train.py` leaves in it:
- `results.json`: a finished run (loaded as a `Run`);
- `failed.json` and no results: a failed job of a multirun;
- `config.yaml`, `checkpoint.pt` or `train.log` (Hydra's job log) and neither of the above:
  an unfinished run (running, waiting for its dataset, killed, or waiting for a resume).
Unfinished and failed runs are counted and listed, never used for a number.

Which runs are which (`Run.kind`):
- `sensitivity` not null: a row of a sensitivity design (Table III);
- else `study` not null: a trial of a hyperparameter search (the hyperparameter-tolerance
  metric);
- else a training run (Table II, learning curves, Wasserstein, the other spider metrics).

Which runs share a cell: the budget, the algorithm and the *variant* must match. The variant
is every setting a run was given that is not part of the protocol: its task overrides
(`results.json` `overrides`) minus the keys the protocol varies or that do not change what is
trained (the keys `conf/train/config.yaml` leaves out of run directory names: algo, env, demos,
seed, experiment, budget, threads, progress, device, logger; plus `data.*` (where datasets
live; their content is fingerprinted), `hydra.*` / `hydra/*`, the search group and
`sensitivity.row`), plus `run_tag` when set (also by an experiment file). A trial's `algo.*`
values are its search point, not a variant. Sorted and joined with spaces; "" is the protocol
setting. Runs written before `overrides` was recorded get
their variant from `run_tag` alone (`Run.overrides_recorded` is False; listed in the report).
"""
from __future__ import annotations

import csv
import functools
import json
import math
import os
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
ENV_ORDER = ("zero_noise", "low_noise", "high_noise")
ALGO_ORDER = ("bc", "ibc", "dagger", "gail", "act", "diffusion")
ALGO_NAMES = {"bc": "BC", "ibc": "IBC", "dagger": "DAgger", "gail": "GAIL", "act": "ACT",
              "diffusion": "Diffusion", "expert": "Expert"}
SKIP_DIRS = {"logs", "wandb", "eval", "tensorboard", "videos", "__pycache__"}
# the loss curve each algorithm logs (the first key found in its CSV logs is plotted)
LOSS_KEYS = ("train/loss", "train/nll", "train/disc_loss")


class RunsError(ValueError):
    """The runs cannot make a report (no folder, no finished run)."""


@functools.lru_cache(maxsize=1)
def protocol_keys() -> frozenset[str]:
    """Override keys that never make a variant: those `conf/train/config.yaml` keeps out of run
    directory names (run_tag aside: it names a variant), read from that file."""
    conf = yaml.safe_load((ROOT / "conf" / "train" / "config.yaml").read_text())
    keys = set(conf["hydra"]["job"]["config"]["override_dirname"]["exclude_keys"])
    return frozenset(keys - {"run_tag"} | {"hparams_search", "study", "trial", "sensitivity"})


@functools.lru_cache(maxsize=1)
def default_choices() -> frozenset[str]:
    """`group=option` for each group's default in `conf/train/config.yaml` (`scene=reference`):
    naming the default on the command line is the protocol setting, not a variant."""
    conf = yaml.safe_load((ROOT / "conf" / "train" / "config.yaml").read_text())
    return frozenset(f"{k}={v}" for d in conf["defaults"] if isinstance(d, dict)
                     for k, v in d.items() if isinstance(v, str) and "$" not in v)


NON_VARIANT_PREFIXES = ("data.", "hydra.", "hydra/", "hparams_search.")
DESIGN_ROW = "sensitivity.row"  # the row of a design; its other keys (perturbation) are variants


def override_key(override: str) -> str:
    """'+algo.lr=1e-4' -> 'algo.lr'."""
    return override.split("=", 1)[0].lstrip("+~")


def variant_of(overrides: list[str] | None, run_tag: str = "", kind: str = "training") -> str:
    """The non-protocol settings of a run as one sorted string ("" = the protocol's)."""
    keep = []
    for o in overrides or []:
        key = override_key(o)
        if (key in protocol_keys() or key == DESIGN_ROW or key.startswith(NON_VARIANT_PREFIXES)
                or o.lstrip("+") in default_choices()):
            continue
        if kind == "trial" and key.startswith("algo."):
            continue  # a trial's algo.* values are its search point, not a variant
        keep.append(o.lstrip("+"))
    if run_tag and not any(override_key(o) == "run_tag" for o in keep):
        keep.append(f"run_tag={run_tag}")
    return " ".join(sorted(keep))


def chunk_stride(config: dict | None) -> int:
    """Control steps per policy decision: `action_horizon` for a chunked policy (ACT,
    Diffusion) that executes its chunks open loop, 1 otherwise (ACT with temporal
    ensembling decides every step)."""
    algo = (config or {}).get("algo") or {}
    a = algo.get("action_horizon")
    if a is None or algo.get("temporal_ensemble"):
        return 1
    return max(int(a), 1)


def chunk_rows(rollout: np.ndarray, stride: int) -> np.ndarray:
    """Indices of the logged samples (one per live rollout per control step, in time order)
    at which a chunked policy made a decision: every `stride`-th step of each rollout from
    its first. Those rows pair the newest observation with the first executed action of the
    chunk, as the authors' reference implementation pairs them."""
    rollout = np.asarray(rollout)
    if stride <= 1:
        return np.arange(len(rollout))
    order = np.argsort(rollout, kind="stable")
    sorted_r = rollout[order]
    first = np.searchsorted(sorted_r, sorted_r, side="left")
    t = np.empty(len(rollout), dtype=np.int64)
    t[order] = np.arange(len(rollout)) - first
    return np.nonzero(t % stride == 0)[0]


@functools.lru_cache(maxsize=None)
def learns_from_demos(algorithm: str) -> bool:
    """False for an algorithm taught by an oracle (DAgger): its demo count is moot."""
    from algorithms import config

    try:
        return config.learns_from_demos(algorithm)
    except config.AlgoConfigError:
        return True


@dataclass
class Run:
    """One finished run, as `results.json` (and `config.yaml`) describe it."""

    path: Path
    algorithm: str
    env: str
    demos: int
    seed: int
    budget: str
    kind: str
    variant: str
    evaluations: list[dict]
    best: dict
    best_index: int
    rollouts: int
    train_wall_s: float
    dataset: str | None
    study: str | None = None
    trial: int | None = None
    sensitivity: dict | None = None
    stride: int = 1
    overrides_recorded: bool = True
    results: dict = field(default_factory=dict, repr=False)

    @property
    def external(self) -> bool:
        """A policy trained elsewhere, scored by `evaluate.py policy=`: one evaluation, no
        training record (no learning curve, no time to its policy)."""
        return bool(self.results.get("external"))

    @property
    def series(self) -> tuple[str, str]:
        """(algorithm, variant): one line of a figure, one row group of a table."""
        return self.algorithm, self.variant

    def best_return_stats(self) -> tuple[int, float, float]:
        """(rollouts, mean, sample std) of the tagged (best-evaluation) rollouts' returns; the
        std is NaN for a single rollout (`bimanual.stats`; `metrics.pooled_mean_std` takes it
        as no spread), also for an old record without per-rollout returns whose `return_se` is
        absent or null."""
        returns = self.best.get("returns")
        if returns:
            from bimanual.stats import mean_std  # lazy: importing bimanual loads torch

            mean, std, n = mean_std(returns)
            return n, mean, std
        n = int(self.rollouts)
        se = self.best.get("return_se")
        return n, float(self.best["return_mean"]), math.nan if se is None else float(se) * math.sqrt(n)

    @property
    def best_rollouts(self) -> int:
        return len(self.best["returns"]) if self.best.get("returns") else int(self.rollouts)

    def samples(self) -> tuple[np.ndarray, int] | None:
        """(pairs, observation size): the best evaluation's state-action pairs [observation,
        action], one row per policy decision (`chunk_rows`); None without `best_rollouts.npz`."""
        path = self.path / "best_rollouts.npz"
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                rows = chunk_rows(z["rollout"], self.stride)
                obs = z["observation"][rows].reshape(len(rows), -1)
                pairs = np.concatenate([obs, z["action"][rows].reshape(len(rows), -1)], axis=1)
                return pairs.astype(np.float64), obs.shape[1]
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as err:
            # one damaged file costs its run's samples, not the report
            print(f"warning: {path} does not read ({' '.join(str(err).split())[:200]}); its "
                  f"rollouts are left out", file=sys.stderr)
            return None

    def loss_curve(self) -> tuple[str, np.ndarray, np.ndarray] | None:
        """(key, steps, values) of the run's training-loss log (CSV logger), or None."""
        for key in LOSS_KEYS:
            files = sorted((self.path / "logs").glob(f"*/scalars/{key}.csv"))
            if files:
                steps, values = [], []
                with open(files[0], newline="") as fh:
                    for row in csv.reader(fh):
                        try:
                            s, v = float(row[0]), float(row[1])
                        except (ValueError, IndexError):
                            continue
                        steps.append(s)
                        values.append(v)
                if steps:
                    return key, np.asarray(steps), np.asarray(values)
        return None


@dataclass
class Incomplete:
    """A run directory without results: unfinished or failed."""

    path: Path
    status: str   # unfinished | failed | unreadable
    detail: str = ""


@dataclass
class Scan:
    roots: list[Path]
    runs: list[Run]
    incomplete: list[Incomplete]
    duplicates: list[tuple[Path, Path]]  # (ignored, kept): same cell key and seed

    def count(self, status: str) -> int:
        return sum(1 for i in self.incomplete if i.status == status)

    def summary(self) -> str:
        kinds = {k: sum(1 for r in self.runs if r.kind == k) for k in ("training", "sensitivity", "trial")}
        parts = [f"{len(self.runs)} finished run(s) ({kinds['training']} training, "
                 f"{kinds['sensitivity']} sensitivity, {kinds['trial']} search trial(s))"]
        parts += [f"{self.count(s)} {s}" for s in ("unfinished", "failed", "unreadable") if self.count(s)]
        if self.duplicates:
            parts.append(f"{len(self.duplicates)} duplicate(s) ignored")
        return ", ".join(parts)


def _read_yaml(path: Path) -> dict | None:
    try:
        return yaml.safe_load(path.read_text()) if path.exists() else None
    except (OSError, yaml.YAMLError):
        return None


def describe_config(config: dict | None) -> str:
    if not config:
        return ""
    algo = (config.get("algo") or {}).get("name", "?")
    env = (config.get("env") or {}).get("name", "?")
    return f"{algo} {env} demos={config.get('demos', '?')} seed={config.get('seed', '?')}"


def load_run(path: Path) -> Run:
    """A `Run` from a directory holding `results.json`; ValueError/KeyError when unreadable."""
    res = json.loads((path / "results.json").read_text())
    config = _read_yaml(path / "config.yaml")
    evaluations = list(res["evaluations"])
    best = dict(res["best"])
    if "eval_index" in best:
        best_index = int(best["eval_index"])
    else:  # train.py keeps the first evaluation with the highest mean return
        best_index = int(np.argmax([e["return_mean"] for e in evaluations]))
    kind = ("sensitivity" if res.get("sensitivity") is not None
            else "trial" if res.get("study") is not None else "training")
    recorded = "overrides" in res
    run_tag = str((config or {}).get("run_tag") or "")
    return Run(path=path, algorithm=str(res["algorithm"]), env=str(res["env"]),
               demos=int(res["demos"]), seed=int(res["seed"]),
               budget=str(res.get("budget") or "unknown"), kind=kind,
               # a policy trained elsewhere, scored by `evaluate.py policy=`: marked in every table
               variant="external" if res.get("external") else variant_of(res.get("overrides"), run_tag, kind),
               evaluations=evaluations, best=best, best_index=best_index,
               rollouts=int(res.get("rollouts") or len(best.get("returns") or []) or 1),
               train_wall_s=float(res.get("train_wall_s") or 0.0), dataset=res.get("dataset"),
               study=res.get("study"), trial=res.get("trial"), sensitivity=res.get("sensitivity"),
               stride=chunk_stride(config), overrides_recorded=recorded, results=res)


def cell_key(run: Run) -> tuple:
    """Runs with the same key are repeats of one setting (only the seed may differ)."""
    design_row = (run.sensitivity or {}).get("row") if run.kind == "sensitivity" else None
    return (run.kind, run.budget, run.algorithm, run.variant, run.env, run.demos,
            run.study, run.trial, design_row)


def find_runs(roots, skip: Path | None = None) -> Scan:
    """Every run directory under `roots` (folders; a missing one is a `RunsError`). `skip`:
    a folder never entered (the report's own output)."""
    roots = [Path(r) for r in ([roots] if isinstance(roots, (str, os.PathLike)) else roots)]
    for r in roots:
        if not r.is_dir():
            raise RunsError(f"runs={r} is not a folder; pass the folder train.py wrote runs to "
                            f"(e.g. runs=outputs/runs)")
    skip = skip.resolve() if skip else None
    runs, incomplete, seen, duplicates = [], [], {}, []
    for root in roots:
        for dirpath, dirnames, filenames in os.walk(root):
            here = Path(dirpath)
            dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and d not in SKIP_DIRS
                                 and (skip is None or (here / d).resolve() != skip))
            names = set(filenames)
            if "results.json" in names:
                dirnames[:] = []
                try:
                    run = load_run(here)
                except (ValueError, KeyError, TypeError, OSError) as err:
                    incomplete.append(Incomplete(here, "unreadable", f"results.json: {err}"))
                    print(f"skipped: {here / 'results.json'} does not read "
                          f"({' '.join(str(err).split())[:200]})", file=sys.stderr)
                    continue
                key = cell_key(run) + (run.seed,)
                if key in seen:
                    duplicates.append((here, seen[key]))
                    continue
                seen[key] = here
                runs.append(run)
            elif "failed.json" in names:
                dirnames[:] = []
                try:
                    detail = json.loads((here / "failed.json").read_text()).get("error", "")
                except (ValueError, OSError) as err:
                    detail = f"failed.json unreadable: {err}"
                incomplete.append(Incomplete(here, "failed", str(detail)))
            elif names & {"checkpoint.pt", "config.yaml", "train.log"}:
                dirnames[:] = []
                incomplete.append(Incomplete(here, "unfinished",
                                             describe_config(_read_yaml(here / "config.yaml"))))
    return Scan(roots=roots, runs=runs, incomplete=incomplete, duplicates=duplicates)


# ------------------------------------------------------------------------------ expert
def resolve_dataset(path: str | None) -> Path | None:
    """A run's dataset folder; a relative one (train.py ran with data.root relative to its
    working directory) is looked up from here, then from this checkout's root."""
    if not path:
        return None
    p = Path(path)
    if p.is_absolute():
        return p
    return next((base / p for base in (Path.cwd(), ROOT) if (base / p).exists()), Path.cwd() / p)


EXPERT_RECORDS = ROOT / "results" / "expert"  # committed dataset metadata (sweeps.records --expert)


@functools.lru_cache(maxsize=None)
def _meta(folder: Path) -> dict | None:
    """A dataset's meta.json, or, when the dataset is not on this machine, the committed
    record of it: `results/expert/<scene>/<level>/<split>/meta.json` (a fresh clone has the
    records, not the datasets)."""
    for candidate in (folder, EXPERT_RECORDS.joinpath(*folder.parts[-3:])):
        try:
            return json.loads((candidate / "meta.json").read_text())
        except (OSError, ValueError):
            continue
    return None


def expert_returns(dataset: str | None, n: int) -> list[float] | None:
    """Returns of the first `n` expert episodes of a dataset ("the first nt expert
    trajectories as algorithm expert", as the reference has it), or None when unavailable
    (missing dataset or fewer than n episodes). The datasets keep successful episodes only."""
    folder = resolve_dataset(dataset)
    meta = _meta(folder) if folder else None
    if not meta or len(meta.get("returns", [])) < n:
        return None
    return [float(r) for r in meta["returns"][:n]]


def expert_attempted_success(dataset: str | None) -> float | None:
    """The expert's success rate over all episodes it attempted while the dataset was made."""
    folder = resolve_dataset(dataset)
    meta = _meta(folder) if folder else None
    return (meta or {}).get("summary", {}).get("success_rate")


@functools.lru_cache(maxsize=2)  # ~100 MB per 200-episode dataset
def expert_pairs(dataset: str, n: int) -> np.ndarray | None:
    """[observation, action] of every transition of the first `n` expert episodes (one row
    per control step), validated by `bimanual.dataset.load_dataset`; None when unavailable."""
    from bimanual.dataset import DatasetError, load_dataset

    folder = resolve_dataset(dataset)
    if folder is None:
        return None
    try:
        ds = load_dataset(folder, n_episodes=n)
    except DatasetError:
        return None
    obs = ds.data["observation"].numpy().reshape(len(ds.data), -1)
    act = ds.data["action"].numpy().reshape(len(ds.data), -1)
    return np.concatenate([obs, act], axis=1).astype(np.float64)


def env_sort_key(env: str):
    return (ENV_ORDER.index(env) if env in ENV_ORDER else len(ENV_ORDER), env)


def series_sort_key(series: tuple[str, str]):
    algo, variant = series
    return (ALGO_ORDER.index(algo) if algo in ALGO_ORDER else len(ALGO_ORDER), algo, variant)


def series_label(series: tuple[str, str]) -> str:
    algo, variant = series
    name = ALGO_NAMES.get(algo, algo)
    return f"{name} [{variant}]" if variant else name
