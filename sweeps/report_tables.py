"""The report's numbers per budget: Table II (noise x demo count), Table III (sensitivity), the
spider metrics, the Wasserstein distances and the learning curves, from loaded `Run`s.

Every cell holds the runs behind it (`Cell.n`); a cell without runs is missing, never filled
in. Only runs of one budget meet in a table, and only runs of one (algorithm, variant) in a
cell (`sweeps.runs`). The writers render each table as Markdown, CSV and LaTeX (`Grid`).
"""
from __future__ import annotations

import csv
import itertools
import math
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sweeps import metrics
from sweeps.runs import (ALGO_NAMES, Run, env_sort_key, expert_attempted_success, expert_pairs,
                         expert_returns, learns_from_demos, series_label, series_sort_key)

EXPERT = ("expert", "")
ENV_ORDER_GLANCE = ("zero_noise", "low_noise", "high_noise")
LOW_HIGH = ("low_noise", "high_noise")
ZERO = "zero_noise"
SPIDER_AXES = ("hyperparameter tolerance", "noise tolerance", "compute efficiency",
               "performance", "training stability")
ENV_TITLES = {"zero_noise": "Zero Noise", "low_noise": "Low Noise", "high_noise": "High Noise"}


@dataclass
class Settings:
    resamples: int = 2000
    level: float = 0.95
    seed: int = 0
    w_env: str = ZERO
    w_demos: int | None = None
    w_samples: int = 2000


def fmt(x, digits: int = 2) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text  # no "-0.00"


# ---------------------------------------------------------------------------- cells
@dataclass
class Cell:
    """One table cell: per-unit values (runs, design rows or expert episodes) summarised."""

    n: int
    unit: str = "runs"
    z: tuple[float, float] = (math.nan, math.nan)              # mean, SE
    ret: tuple[float, float, float] = (math.nan, math.nan, math.nan)   # mean, CI lo, hi
    success: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    replicated_from: int | None = None
    paths: list[str] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)

    @property
    def missing(self) -> bool:
        return self.n == 0


def make_cell(z, returns, successes, s: Settings, unit="runs", paths=(), replicated_from=None) -> Cell:
    if len(returns) == 0:
        return Cell(0, unit, replicated_from=replicated_from)
    zm, zse, _ = metrics.mean_se(z)
    rm, _, _ = metrics.mean_se(returns)
    sm, _, _ = metrics.mean_se(successes)
    return Cell(len(returns), unit, (zm, zse),
                (rm, *metrics.bootstrap_ci(returns, s.resamples, s.seed, s.level)),
                (sm, *metrics.bootstrap_ci(successes, s.resamples, s.seed, s.level)),
                replicated_from, [str(p) for p in paths])


def run_cell(runs: list[Run], pool, s: Settings, unit="runs", replicated_from=None) -> Cell:
    mean, std, _ = pool
    returns = [r.best["return_mean"] for r in runs]
    cell = make_cell(list(metrics.standardise(returns, mean, std)), returns,
                     [r.best["success_rate"] for r in runs], s, unit, [r.path for r in runs],
                     replicated_from)
    cell.seeds = sorted(r.seed for r in runs)
    return cell


def expert_cell(dataset: str | None, n: int, pool, s: Settings) -> Cell:
    returns = expert_returns(dataset, n)
    if returns is None:
        return Cell(0, "episodes")
    mean, std, _ = pool
    return make_cell(list(metrics.standardise(returns, mean, std)), returns, [1.0] * len(returns),
                     s, "episodes", [dataset])


def cell_text(c: Cell) -> str:
    """'0.36 ± 0.01 (n=3)'; missing cells say so."""
    unit = " ep." if c.unit == "episodes" else ""
    if c.missing:
        return "missing (n=0)"
    rep = f", † from {c.replicated_from}" if c.replicated_from is not None else ""
    return f"{fmt(c.z[0])} ± {fmt(c.z[1])} (n={c.n}{unit}{rep})"


def ci_text(v: tuple[float, float, float], digits=1, scale=1.0) -> str:
    m, lo, hi = (x * scale for x in v)
    return "n/a" if not math.isfinite(m) else f"{m:.{digits}f} [{fmt(lo, digits)}, {fmt(hi, digits)}]"


def most_common(values):
    values = [v for v in values if v]
    return Counter(values).most_common(1)[0][0] if values else None


# ------------------------------------------------------------------------ Table II
@dataclass
class NoiseTable:
    budget: str
    envs: list[str]
    rows: list[tuple[tuple[str, str], int]]
    cells: dict
    pool: tuple[float, float, int]
    notes: list[str]


def noise_table(runs: list[Run], s: Settings) -> NoiseTable | None:
    """Table II over the training runs of one budget (`runs`). Pool: the tagged rollouts of
    all of them (every algorithm, variant, env and demo count; the expert is not in the pool
    and is scored with the pool's statistics). A cell: mean over seeds of each run's mean z
    +- SE over seeds. An oracle-taught algorithm (DAgger) without runs at a demo count shows
    its runs at its largest demo count there, marked replicated (†)."""
    train = [r for r in runs if r.kind == "training"]
    if not train:
        return None
    pool = metrics.pooled_mean_std(r.best_return_stats() for r in train)
    envs = sorted({r.env for r in train}, key=env_sort_key)
    demo_counts = sorted({r.demos for r in train if learns_from_demos(r.algorithm)}
                         or {r.demos for r in train})
    by_cell = defaultdict(list)
    for r in train:
        by_cell[(r.series, r.demos, r.env)].append(r)
    rows, cells = [], {}
    for series in sorted({r.series for r in train}, key=series_sort_key):
        own = [r for r in train if r.series == series]
        counts = sorted(set(demo_counts) | {r.demos for r in own})
        for d in counts:
            rows.append((series, d))
            for env in envs:
                here = sorted(by_cell[(series, d, env)], key=lambda r: r.seed)
                source = None
                if not here and not learns_from_demos(series[0]):
                    have = [r.demos for r in own if r.env == env]
                    if have:
                        source = max(have)
                        here = sorted(by_cell[(series, source, env)], key=lambda r: r.seed)
                cells[(series, d, env)] = run_cell(here, pool, s, replicated_from=source)
    notes = []
    for d in demo_counts:
        rows.append((EXPERT, d))
        for env in envs:
            dataset = most_common(r.dataset for r in train if r.env == env)
            cells[(EXPERT, d, env)] = expert_cell(dataset, d, pool, s)
            others = {r.dataset for r in train if r.env == env} - {dataset}
            if others:
                notes.append(f"{env}: the expert row uses {dataset}; runs also used {sorted(others)}")
    for env in envs:
        attempted = expert_attempted_success(most_common(r.dataset for r in train if r.env == env))
        if attempted is not None:
            notes.append(f"Expert, {ENV_TITLES.get(env, env)}: the dataset keeps successful episodes "
                         f"only (success 100% by construction); the expert succeeded in "
                         f"{100 * attempted:.1f}% of the episodes it attempted.")
    return NoiseTable(train[0].budget, envs, rows, cells, pool, notes)


def noise_grids(t: NoiseTable) -> tuple["Grid", "Grid"]:
    """(normalised grid as the paper's Table II, raw return and success grid)."""
    head = ["Alg.", "N.T."] + [ENV_TITLES.get(e, e) for e in t.envs]
    norm, raw = [], []
    for series, d in t.rows:
        label = ALGO_NAMES["expert"] if series == EXPERT else series_label(series)
        norm.append([label, str(d)] + [cell_text(t.cells[(series, d, e)]) for e in t.envs])
        line = [label, str(d)]
        for e in t.envs:
            c = t.cells[(series, d, e)]
            unit = " ep." if c.unit == "episodes" else ""
            line += ["missing" if c.missing else f"{ci_text(c.ret)} (n={c.n}{unit})",
                     "missing" if c.missing else ci_text(c.success, 0, 100.0)]
        raw.append(line)
    raw_head = ["Alg.", "N.T."] + [f"{ENV_TITLES.get(e, e)} {k}" for e in t.envs
                                   for k in ("return [95% CI]", "success % [95% CI]")]
    mean, std, n = t.pool
    cap = (f"Table II, budget={t.budget}: normalised return, mean ± 1 SE over seeds (n runs per "
           f"cell; † = replicated from that demo count). Pool: {n} tagged rollouts, mean "
           f"{fmt(mean)}, std {fmt(std)}.")
    raw_cap = (f"Table II (raw), budget={t.budget}: best-evaluation return and success rate, mean "
               f"over seeds with percentile-bootstrap 95% CIs over seeds (n/a for a single run).")
    return Grid(head, norm, cap), Grid(raw_head, raw, raw_cap)


def seeds_text(seeds: list[int]) -> str:
    """[0, 1, 2, 4] -> '0-2, 4'."""
    out, seeds = [], sorted(set(seeds))
    for k, group in itertools.groupby(enumerate(seeds), lambda p: p[1] - p[0]):
        run = [v for _, v in group]
        out.append(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}")
    return ", ".join(out)


def glance_seeds(by_env: dict[str, list[int]]) -> str:
    """One seed list when every noise level has the same seeds, else one per level
    ('zero 0-2; high 0'), so a row never hides which level has fewer."""
    texts = {e: seeds_text(s) for e, s in by_env.items()}
    if len(set(texts.values())) == 1:
        return next(iter(texts.values()))
    return "; ".join(f"{e.removesuffix('_noise')} {s}" for e, s in texts.items())


def glance_grid(noise_tables: list[NoiseTable], paper: dict) -> Grid:
    """The README's results at a glance: per budget, every algorithm at the largest demo
    count, success at the best evaluation and normalised return per noise level, the seeds
    behind them, and the paper's normalised return beside them (`paper`: algorithm -> env ->
    value, from conf/report/config.yaml)."""
    envs = [e for e in ENV_ORDER_GLANCE if any(e in t.envs for t in noise_tables)]
    head = ["algorithm", "budget", "variant", "seeds"]
    for e in envs:
        head += [f"{ENV_TITLES[e]}: success", f"{ENV_TITLES[e]}: return", f"{ENV_TITLES[e]}: normalised"]
    head += [f"paper, {ENV_TITLES[e]}" for e in envs]
    body = []
    for t in noise_tables:
        largest = max(d for _, d in t.rows)
        for series, d in t.rows:
            if d != largest:
                continue
            cells = [t.cells.get((series, d, e)) for e in envs]
            live = {e: c for e, c in zip(envs, cells) if c is not None and not c.missing}
            if not live:
                continue
            expert = series == EXPERT
            seeds = "episodes" if expert else glance_seeds({e: c.seeds for e, c in live.items()})
            row = [ALGO_NAMES.get(series[0], series[0]), t.budget,
                   "-" if expert or not series[1] else series[1], seeds]
            for c in cells:
                if c is None or c.missing:
                    row += ["not run"] * 3
                else:
                    row += [f"{100 * c.success[0]:.0f} %", fmt(c.ret[0], 1),
                            f"{fmt(c.z[0])} ± {fmt(c.z[1])} (n={c.n})"]
            name = "expert" if expert else series[0]
            row += [fmt((paper.get(name) or {}).get(e)) if not series[1] or expert else "-"
                    for e in envs]
            body.append(row)
    return Grid(head, body, "Results at a glance (generated by `python -m sweeps.report "
                            "runs=results`): each algorithm at the largest demo count of its "
                            "budget; success at the best evaluation (by mean return) and its mean "
                            "return, mean over seeds; normalised return within its budget's pool of rollouts, mean "
                            "± 1 SE over seeds; the paper's normalised return (10 seeds, 200 "
                            "demos) beside it. A reduced budget is never the paper's setting.")


CSV_FIELDS = ("budget", "table", "algorithm", "variant", "demos", "env", "n", "unit",
              "replicated_from", "z_mean", "z_se", "return_mean", "return_ci_lo", "return_ci_hi",
              "success_mean", "success_ci_lo", "success_ci_hi", "pool_mean", "pool_std",
              "pool_rollouts", "runs")


def cell_record(budget, table, series, demos, env, c: Cell, pool, **extra) -> dict:
    return dict(budget=budget, table=table, algorithm=series[0], variant=series[1], demos=demos,
                env=env, n=c.n, unit=c.unit,
                replicated_from="" if c.replicated_from is None else c.replicated_from,
                z_mean=c.z[0], z_se=c.z[1], return_mean=c.ret[0], return_ci_lo=c.ret[1],
                return_ci_hi=c.ret[2], success_mean=c.success[0], success_ci_lo=c.success[1],
                success_ci_hi=c.success[2], pool_mean=pool[0], pool_std=pool[1],
                pool_rollouts=pool[2], runs=";".join(c.paths), **extra)


def noise_records(t: NoiseTable) -> list[dict]:
    return [cell_record(t.budget, "noise", series, d, e, t.cells[(series, d, e)], t.pool)
            for series, d in t.rows for e in t.envs]


# ----------------------------------------------------------------------- Table III
@dataclass
class SensitivityTable:
    budget: str
    rows: list[tuple[tuple[str, str], str, int]]   # (series, env, demos)
    cells: dict
    design_rows: dict                              # row key -> (rows done, rows in design)
    pool: tuple[float, float, int]


def sensitivity_table(runs: list[Run], s: Settings) -> SensitivityTable | None:
    """Table III over the sensitivity runs of one budget: the same procedure as Table II with
    its own pool (all tagged rollouts of the sensitivity runs), a cell = mean z over the
    design rows' runs +- SE over them; the expert row is the first `demos` episodes of the
    runs' dataset, scored with the same pool."""
    sens = [r for r in runs if r.kind == "sensitivity"]
    if not sens:
        return None
    pool = metrics.pooled_mean_std(r.best_return_stats() for r in sens)
    groups = defaultdict(list)
    for r in sens:
        groups[(r.series, r.env, r.demos)].append(r)
    rows, cells, design = [], {}, {}
    for key in sorted(groups, key=lambda k: (series_sort_key(k[0]), env_sort_key(k[1]), k[2])):
        here = sorted(groups[key], key=lambda r: ((r.sensitivity or {}).get("row", 0), r.seed))
        rows.append(key)
        cells[key] = run_cell(here, pool, s, unit="rows")
        done = len({(r.sensitivity or {}).get("row") for r in here})
        total = max(int((r.sensitivity or {}).get("rows") or 0) for r in here) or None
        design[key] = (done, total)
    for env, demos in sorted({(k[1], k[2]) for k in rows}, key=lambda k: (env_sort_key(k[0]), k[1])):
        dataset = most_common(r.dataset for r in sens if r.env == env and r.demos == demos)
        key = (EXPERT, env, demos)
        rows.append(key)
        cells[key] = expert_cell(dataset, demos, pool, s)
        design[key] = (None, None)
    return SensitivityTable(sens[0].budget, rows, cells, design, pool)


def sensitivity_grid(t: SensitivityTable) -> "Grid":
    head = ["Alg.", "env", "N.T.", "design rows done", "normalised return", "return [95% CI]",
            "success % [95% CI]"]
    body = []
    for key in t.rows:
        series, env, demos = key
        c = t.cells[key]
        done, total = t.design_rows[key]
        label = ALGO_NAMES["expert"] if series == EXPERT else series_label(series)
        rows_done = "" if done is None else f"{done} of {total if total else '?'}"
        body.append([label, env, str(demos), rows_done, cell_text(c),
                     "missing" if c.missing else ci_text(c.ret),
                     "missing" if c.missing else ci_text(c.success, 0, 100.0)])
    mean, std, n = t.pool
    cap = (f"Table III, budget={t.budget}: sensitivity, normalised return mean ± 1 SE over the "
           f"design rows' runs (n), success rate with bootstrap 95% CIs. Pool: {n} tagged "
           f"rollouts of the sensitivity runs, mean {fmt(mean)}, std {fmt(std)}.")
    return Grid(head, body, cap)


def sensitivity_records(t: SensitivityTable) -> list[dict]:
    out = []
    for key in t.rows:
        series, env, demos = key
        done, total = t.design_rows[key]
        out.append(cell_record(t.budget, "sensitivity", series, demos, env, t.cells[key], t.pool,
                               design_rows_done="" if done is None else done,
                               design_rows="" if total is None else total))
    return out


# ---------------------------------------------------------------------------- spider
@dataclass
class SpiderTable:
    budget: str
    series: list[tuple[str, str]]
    values: dict     # (series, axis) -> (value, n runs behind it)
    seconds: dict    # series -> mean seconds to the selected policy


def spider_table(runs: list[Run]) -> SpiderTable | None:
    """The five §VI metrics per (algorithm, variant) of one budget (`sweeps.metrics`):
    hyperparameter tolerance from the algorithm's search trials (any variant), the others
    from its training runs. A metric without runs behind it is NaN (drawn as a gap)."""
    train = [r for r in runs if r.kind == "training"]
    trials = [r for r in runs if r.kind == "trial"]
    series = sorted({r.series for r in train} | {(r.algorithm, "") for r in trials
                                                 if r.algorithm not in {t.algorithm for t in train}},
                    key=series_sort_key)
    if not series:
        return None
    values, seconds = {}, {}
    for sr in series:
        mine = [r for r in train if r.series == sr]
        tr = [r for r in trials if r.algorithm == sr[0]]
        values[(sr, "hyperparameter tolerance")] = (
            metrics.hyperparameter_tolerance([r.best["success_rate"] for r in tr]), len(tr))
        noisy = [r for r in mine if r.env in LOW_HIGH]
        values[(sr, "noise tolerance")] = (metrics.noise_tolerance(
            [r.best["success_rate"] for r in noisy], [r.best_rollouts for r in noisy]), len(noisy))
        zero = [r for r in mine if r.env == ZERO]
        values[(sr, "performance")] = (metrics.performance(
            [r.best["success_rate"] for r in zero], [r.best_rollouts for r in zero]), len(zero))
        trained = [r for r in mine if not r.external]  # no training record here
        values[(sr, "training stability")] = (metrics.training_stability(
            [[e["return_mean"] for e in r.evaluations] for r in trained]), len(trained))
        times = [metrics.time_to_selected_policy(r.evaluations, r.best_index, r.train_wall_s)
                 for r in trained]
        times = [t for t in times if math.isfinite(t)]
        seconds[sr] = float(np.mean(times)) if times else math.nan
        values[(sr, "compute efficiency")] = (math.nan, len(times))
    for sr, v in metrics.compute_efficiency(seconds).items():
        values[(sr, "compute efficiency")] = (v, values[(sr, "compute efficiency")][1])
    return SpiderTable(runs[0].budget, series, values, seconds)


def spider_grid(t: SpiderTable) -> "Grid":
    head = ["Alg."] + [a for a in SPIDER_AXES] + ["mean s to selected policy"]
    body = [[series_label(sr)] + [
        f"{fmt(t.values[(sr, a)][0], 1)} (n={t.values[(sr, a)][1]})" for a in SPIDER_AXES]
        + [fmt(t.seconds.get(sr), 0)] for sr in t.series]
    cap = (f"Spider metrics, budget={t.budget}, in [0, 100] (n = runs or trials behind each; "
           f"n/a = no runs, drawn as a gap).")
    return Grid(head, body, cap)


def spider_records(t: SpiderTable) -> list[dict]:
    return [dict(budget=t.budget, algorithm=sr[0], variant=sr[1], metric=a,
                 value=t.values[(sr, a)][0], n=t.values[(sr, a)][1],
                 mean_seconds_to_selected=t.seconds.get(sr, math.nan))
            for sr in t.series for a in SPIDER_AXES]


# ----------------------------------------------------------------------- Wasserstein
@dataclass
class WassersteinTable:
    budget: str
    env: str
    demos: int | None
    series: list[tuple[str, str]]
    per_run: list[dict]
    summary: dict    # series -> (mean, se, n) of W1 on [observation, action]
    obs_only: dict   # series -> (mean, se, n) of W1 on the observations alone (a diagnostic)


def wasserstein_table(runs: list[Run], s: Settings, progress=None) -> WassersteinTable | None:
    """W1 of each best policy's state-action pairs to the expert's (the first `demos`
    episodes of the run's dataset) in env `s.w_env` at demo count `s.w_demos` (None: the
    largest with such runs; an oracle-taught algorithm contributes its runs at its own
    largest count), see `metrics.standardised_wasserstein`."""
    cand = [r for r in runs if r.kind == "training" and r.env == s.w_env]
    if not cand:
        return None
    demos = s.w_demos or max((r.demos for r in cand if learns_from_demos(r.algorithm)),
                             default=max(r.demos for r in cand))
    chosen = []
    for sr in sorted({r.series for r in cand}, key=series_sort_key):
        mine = [r for r in cand if r.series == sr]
        at = demos if learns_from_demos(sr[0]) else max(r.demos for r in mine)
        chosen += sorted((r for r in mine if r.demos == at), key=lambda r: r.seed)
    if not chosen:
        return None
    per_run = []
    for r in chosen:
        got = r.samples()
        exp = expert_pairs(r.dataset, demos) if r.dataset else None
        row = dict(budget=r.budget, algorithm=r.algorithm, variant=r.variant, env=r.env,
                   demos=r.demos, seed=r.seed, expert_demos=demos, chunk_stride=r.stride,
                   wasserstein=math.nan, wasserstein_obs=math.nan, policy_pairs=0,
                   expert_pairs=0, run=str(r.path), note="")
        if got is None:
            row["note"] = "no best_rollouts.npz"
        elif exp is None:
            row["note"] = f"expert dataset unavailable ({r.dataset})"
        elif got[0].shape[1] != exp.shape[1]:
            row["note"] = f"feature sizes differ ({got[0].shape[1]} vs {exp.shape[1]})"
        else:
            pol, obs_dim = got
            w, n_p, n_e = metrics.standardised_wasserstein(pol, exp, s.w_samples, s.seed)
            w_obs, _, _ = metrics.standardised_wasserstein(pol, exp, s.w_samples, s.seed,
                                                           columns=slice(0, obs_dim))
            row.update(wasserstein=w, wasserstein_obs=w_obs, policy_pairs=n_p, expert_pairs=n_e)
        per_run.append(row)
        if progress:
            progress(r)
    series = sorted({(r["algorithm"], r["variant"]) for r in per_run}, key=series_sort_key)
    summary = {sr: metrics.mean_se(r["wasserstein"] for r in per_run
                                   if (r["algorithm"], r["variant"]) == sr) for sr in series}
    obs_only = {sr: metrics.mean_se(r["wasserstein_obs"] for r in per_run
                                    if (r["algorithm"], r["variant"]) == sr) for sr in series}
    return WassersteinTable(runs[0].budget, s.w_env, demos, series, per_run, summary, obs_only)


def wasserstein_grid(t: WassersteinTable, s: Settings) -> "Grid":
    body = []
    for sr in t.series:
        m, se, n = t.summary[sr]
        rows = [r for r in t.per_run if (r["algorithm"], r["variant"]) == sr]
        pairs = sorted({(r["policy_pairs"], r["expert_pairs"]) for r in rows if r["policy_pairs"]})
        notes = sorted({r["note"] for r in rows if r["note"]})
        mo, seo, _ = t.obs_only[sr]
        body.append([series_label(sr), str(rows[0]["demos"]), f"{fmt(m, 3)} ± {fmt(se, 3)} (n={n})",
                     f"{fmt(mo, 3)} ± {fmt(seo, 3)}", ", ".join(f"{a}/{b}" for a, b in pairs),
                     str(rows[0]["chunk_stride"]), "; ".join(notes)])
    return Grid(["Alg.", "N.T.", "W1 state-action, mean ± SE over seeds",
                 "W1 observation only", "pairs (policy/expert)", "steps per decision", "note"],
                body, wasserstein_caption(t, s))


def wasserstein_caption(t: WassersteinTable, s: Settings) -> str:
    return (f"Wasserstein distance (W1), budget={t.budget}, {t.env}, {t.demos} demos: each best "
            f"policy's state-action pairs [36-D observation, 18-D action] against the first "
            f"{t.demos} expert episodes'; each feature divided by its pooled std (policy and expert "
            f"samples together, so a feature the expert keeps near-constant cannot dominate); "
            f"up to {s.w_samples} pairs per side drawn uniformly (seed {s.seed}), uniform "
            f"weights, exact OT (POT ot.emd2, ot.dist metric='euclidean'). Chunked policies "
            f"contribute one pair per chunk: the newest observation with the first executed "
            f"action. Mean ± 1 SE over seeds. The observation-only W1 (same rows) separates the state "
            f"distribution from the actions.")


# ------------------------------------------------------------------- learning curves
def learning_curves(runs: list[Run]) -> dict:
    """(env, demos) -> series -> dict(x, return mean/SE, success mean/SE, n) over seeds, by
    evaluation index; x = the evaluation's step as a fraction of the run's last step."""
    train = [r for r in runs if r.kind == "training" and not r.external]
    groups = defaultdict(list)
    for r in train:
        groups[((r.env, r.demos), r.series)].append(r)
    out = defaultdict(dict)
    for (panel, sr), rs in groups.items():
        k_max = max(len(r.evaluations) for r in rs)
        curve = {k: [] for k in ("x", "ret", "ret_se", "succ", "succ_se", "n")}
        for k in range(k_max):
            at = [r for r in rs if len(r.evaluations) > k]
            curve["x"].append(float(np.mean([r.evaluations[k]["step"] / max(r.evaluations[-1]["step"], 1)
                                             for r in at])))
            m, se, n = metrics.mean_se(r.evaluations[k]["return_mean"] for r in at)
            sm, sse, _ = metrics.mean_se(100 * r.evaluations[k]["success_rate"] for r in at)
            for key, v in zip(("ret", "ret_se", "succ", "succ_se", "n"), (m, se, sm, sse, n)):
                curve[key].append(v)
        out[panel][sr] = curve
    return dict(out)


def record_curves(runs: list[Run]) -> dict:
    """series -> (env, demos) -> key -> (x, mean over seeds, n) of every number each
    evaluation records beside its return: the held-out validation (`val/...`) and the latest
    training metrics (`train/...`); x = the evaluation's step as a fraction of the run's last
    step. Noise levels and demo counts stay apart: their data, and so their baselines, differ."""
    groups = defaultdict(list)
    for r in runs:
        if r.kind == "training" and not r.external:
            groups[(r.series, (r.env, r.demos))].append(r)
    out = defaultdict(dict)
    for (sr, cell), rs in sorted(groups.items(), key=lambda g: (series_sort_key(g[0][0]),
                                                                 env_sort_key(g[0][1][0]), g[0][1][1])):
        per_key = defaultdict(lambda: defaultdict(list))  # key -> eval index -> values
        xs = defaultdict(list)
        for r in rs:
            last = max(r.evaluations[-1]["step"], 1)
            for k, e in enumerate(r.evaluations):
                xs[k].append(e["step"] / last)
                for part in ("validation", "training"):
                    for key, v in (e.get(part) or {}).items():
                        if v is not None and math.isfinite(v):
                            per_key[key][k].append(float(v))
        if per_key:
            out[sr][cell] = {key: (np.array([np.mean(xs[k]) for k in sorted(vals)]),
                                   np.array([np.mean(vals[k]) for k in sorted(vals)]),
                                   max(len(v) for v in vals.values()))
                             for key, vals in sorted(per_key.items())}
    return dict(out)


def loss_curves(runs: list[Run]) -> dict:
    """series -> (env, demos) -> (log key, x = step / last evaluation step, mean over seeds,
    n) of the training loss logs (CSV logger), over the steps all the cell's runs logged."""
    train = [r for r in runs if r.kind == "training"]
    groups = defaultdict(list)
    for r in train:
        groups[(r.series, (r.env, r.demos))].append(r)
    out = defaultdict(dict)
    for (sr, panel), rs in groups.items():
        curves = [(r, c) for r in rs if (c := r.loss_curve()) is not None]
        if not curves:
            continue
        key = curves[0][1][0]
        curves = [(r, c) for r, c in curves if c[0] == key]
        common = set(curves[0][1][1].tolist())
        for _, c in curves[1:]:
            common &= set(c[1].tolist())
        steps = np.asarray(sorted(common))
        if len(steps) == 0:
            continue
        vals = np.stack([np.interp(steps, c[1], c[2]) for _, c in curves])
        last = max(float(r.evaluations[-1]["step"]) for r, _ in curves) or 1.0
        out[sr][panel] = (key, steps / last, vals.mean(axis=0), len(curves))
    return dict(out)


# --------------------------------------------------------------------------- writing
TEX_ESCAPES = {"\\": r"\textbackslash{}", "_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#",
               "$": r"\$", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\^{}",
               "±": r"$\pm$", "†": r"$\dagger$"}


class Grid:
    """A table of strings with a caption, rendered as Markdown, HTML or LaTeX."""

    def __init__(self, header: list[str], rows: list[list[str]], caption: str = ""):
        self.header, self.rows, self.caption = header, rows, caption

    def markdown(self) -> str:
        esc = lambda v: str(v).replace("|", "\\|")  # noqa: E731
        lines = ["| " + " | ".join(esc(h) for h in self.header) + " |",
                 "|" + "|".join("---" for _ in self.header) + "|"]
        lines += ["| " + " | ".join(esc(v) for v in row) + " |" for row in self.rows]
        return "\n".join(lines) + "\n"

    def html(self) -> str:
        from html import escape

        head = "".join(f"<th>{escape(h)}</th>" for h in self.header)
        body = "\n".join("<tr>" + "".join(f"<td>{escape(str(v))}</td>" for v in row) + "</tr>"
                         for row in self.rows)
        return f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody>\n</table>\n"

    def latex(self) -> str:
        def tex(v: str) -> str:
            return "".join(TEX_ESCAPES.get(ch, ch) for ch in str(v))

        cols = "l" * len(self.header)
        lines = [r"\begin{table}[t]", r"\centering", rf"\begin{{tabular}}{{{cols}}}", r"\hline",
                 " & ".join(rf"\textbf{{{tex(h)}}}" for h in self.header) + r" \\", r"\hline"]
        lines += [" & ".join(tex(v) for v in row) + r" \\" for row in self.rows]
        lines += [r"\hline", r"\end{tabular}", rf"\caption{{{tex(self.caption)}}}", r"\end{table}"]
        return "\n".join(lines) + "\n"


def evaluation_rows(runs: list[Run]) -> list[dict]:
    """Every evaluation's success of every training run, its mean over the evaluations and
    the best one (by mean return, the one the tables report): how much a run swings."""
    out = []
    for r in sorted((r for r in runs if r.kind == "training"),
                    key=lambda r: (series_sort_key((r.algorithm, r.variant)), env_sort_key(r.env),
                                   r.demos, r.seed)):
        succ = [100.0 * float(e["success_rate"]) for e in r.evaluations]
        held_out = [e.get("validation") or {} for e in r.evaluations]
        out.append(dict(algorithm=r.algorithm, variant=r.variant, env=r.env, demos=r.demos,
                        seed=r.seed, successes=succ, mean_success=float(np.mean(succ)),
                        best_eval=r.best_index + 1, best_success=succ[r.best_index],
                        best_return=float(r.best["return_mean"]),
                        train_min=float(r.train_wall_s) / 60.0,
                        returns=[float(e["return_mean"]) for e in r.evaluations],
                        velocity_errors=[v.get("val/pos_err", math.nan) for v in held_out],
                        velocity_baselines=[v.get("val/baseline_pos_err", math.nan)
                                            for v in held_out],
                        other_mode=next((e["other_mode"]["mode"] for e in r.evaluations
                                         if e.get("other_mode")), None),
                        other_successes=[_pct((e.get("other_mode") or {}).get("success_rate"))
                                         for e in r.evaluations],
                        batch_successes=[_pct((e.get("collection") or {}).get("true_success_rate"))
                                         for e in r.evaluations],
                        batch_returns=[(e.get("collection") or {}).get("true_return_mean", math.nan)
                                       for e in r.evaluations],
                        action_changes=[e.get("action_change", math.nan) for e in r.evaluations],
                        demos_action_change=r.results.get("demos_action_change", math.nan)))
    return out


def _pct(rate: float | None) -> float:
    return math.nan if rate is None else 100.0 * float(rate)


RUN_HEADER = ["Alg.", "variant", "env", "N.T.", "seed"]


def _run_columns(r: dict) -> list[str]:
    """The cells that name a run in the per-run tables (RUN_HEADER)."""
    return [ALGO_NAMES.get(r["algorithm"], r["algorithm"]), r["variant"] or "-", r["env"],
            str(r["demos"]), str(r["seed"])]


def evaluation_grid(rows: list[dict], budget: str) -> "Grid":
    n = max(len(r["successes"]) for r in rows)
    header = (RUN_HEADER + [f"eval {k + 1}" for k in range(n)]
              + ["mean", "best (by return)", "best return", "train min"])
    body = [_run_columns(r)
            + [f"{v:.0f}" for v in r["successes"]] + [""] * (n - len(r["successes"]))
            + [f"{r['mean_success']:.0f}", f"{r['best_success']:.0f} (eval {r['best_eval']})",
               f"{r['best_return']:.2f}", f"{r['train_min']:.1f}" if r["train_min"] > 0 else "n/a"]
            for r in rows]
    return Grid(header, body, f"Success (%) at every evaluation of every training run, its mean "
                              f"over the evaluations and at the best evaluation by mean return "
                              f"(what the tables report), that evaluation's mean return and "
                              f"the run's training wall time in minutes, budget={budget}.")


def learning_grid(rows: list[dict], budget: str) -> "Grid":
    """Learning where success does not show it: every evaluation's mean return, and the
    held-out velocity error at the first and last evaluation beside the mean-action baseline."""
    n = max(len(r["returns"]) for r in rows)

    def error(v: float) -> str:
        return "n/a" if not math.isfinite(v) else f"{v:.2f}"

    body = [_run_columns(r) + [str(round(v)) for v in r["returns"]] + [""] * (n - len(r["returns"]))
            + [error(r["velocity_errors"][0]), error(r["velocity_errors"][-1]),
               error(r["velocity_baselines"][-1])]
            for r in rows]
    header = (RUN_HEADER + [f"eval {k + 1}" for k in range(n)]
              + ["held-out vel. err. first", "last", "mean-action baseline"])
    return Grid(header, body, f"Mean return at every evaluation of every training run, and the "
                              f"held-out velocity error (m/s; validation split) at its first and "
                              f"last evaluation beside the mean-action predictor's, "
                              f"budget={budget}.")


def modes_grid(rows: list[dict], budget: str) -> "Grid | None":
    """A stochastic policy's learning, shown three ways at every evaluation: success acting
    the protocol's way, acting the other way (mean <-> sample) on the same starts and streams,
    and in its own training collections since the previous evaluation (true env outcome).
    None when no run recorded either."""
    rows = [r for r in rows if r["other_mode"] or any(math.isfinite(b) for b in r["batch_successes"])]
    if not rows:
        return None
    n = max(len(r["successes"]) for r in rows)

    def pct(v: float) -> str:
        return "-" if not math.isfinite(v) else f"{v:.0f}"

    body = [_run_columns(r) + [r["other_mode"] or "-"]
            + [f"{pct(p)} / {pct(o)} / {pct(b)}" for p, o, b in
               zip(r["successes"], r["other_successes"], r["batch_successes"])]
            + [""] * (n - len(r["successes"])) for r in rows]
    header = RUN_HEADER + ["other mode"] + [f"eval {k + 1}" for k in range(n)]
    return Grid(header, body, f"Success (%) at every evaluation as protocol / other action mode "
                              f"(the same starts and streams) / the training collections since "
                              f"the previous evaluation (their true env outcome; GAIL and DAgger), "
                              f"'-' where not measured, budget={budget}.")


def action_change_grid(rows: list[dict], budget: str) -> "Grid | None":
    """How much a policy's commanded velocity jumps from one control step to the next, at
    every evaluation, beside the demos' own: a policy whose action jumps (a sampler landing
    somewhere else each step) fails even with a small average action error. None when no run
    recorded it (records made before evaluations measured it)."""
    rows = [r for r in rows if any(math.isfinite(v) for v in r["action_changes"])]
    if not rows:
        return None
    n = max(len(r["action_changes"]) for r in rows)

    def ms(v: float) -> str:
        return "-" if not math.isfinite(v) else f"{v:.3f}"

    body = [_run_columns(r) + [ms(r["demos_action_change"])]
            + [ms(v) for v in r["action_changes"]] + [""] * (n - len(r["action_changes"]))
            for r in rows]
    header = RUN_HEADER + ["demos"] + [f"eval {k + 1}" for k in range(n)]
    return Grid(header, body, f"Step-to-step change of the commanded velocity (m/s per "
                              f"coordinate, mean over the evaluation's rollouts) at every "
                              f"evaluation, beside the training demos' own, budget={budget}.")


def captioned_markdown(grid: "Grid") -> str:
    """A table file's text: the caption, a blank line, the table (`tables/evaluations_*.md`)."""
    return f"{grid.caption}\n\n{grid.markdown()}"


def write_csv(path: Path, records: list[dict], fields=None) -> Path:
    fields = list(fields or (records[0].keys() if records else []))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for rec in records:
            w.writerow({k: ("" if isinstance(v, float) and not math.isfinite(v) else v)
                        for k, v in rec.items()})
    return path
