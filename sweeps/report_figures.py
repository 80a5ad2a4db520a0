"""The report's figures (matplotlib, Agg backend), each written in every configured format.

One colour and one marker per algorithm across all figures; one line style per variant, or,
where a panel shows one algorithm (held-out errors, diagnostics), per noise level and demo
count. A value without runs
behind it is never drawn as 0: spider axes without data are gaps (named in the legend),
Wasserstein bars without data say "missing".
"""
from __future__ import annotations

import math
import zlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sweeps.report_tables import ENV_TITLES, SPIDER_AXES, SpiderTable, WassersteinTable  # noqa: E402
from sweeps.runs import ALGO_ORDER, env_sort_key, series_label, series_sort_key  # noqa: E402

plt.rcParams.update({"svg.hashsalt": "bimanual-report", "font.size": 9})
STYLES = ("-", "--", ":", "-.")


def algo_index(algo: str, spare: int) -> int:
    """An algorithm's place in `ALGO_ORDER`; an unknown one's one of `spare` places after it,
    from a stable hash of its name (Python's `hash` is salted per process, so a report would
    change colours and markers from run to run)."""
    return ALGO_ORDER.index(algo) if algo in ALGO_ORDER else len(ALGO_ORDER) + zlib.crc32(algo.encode()) % spare


def colour(algo: str):
    """A fixed colour per algorithm."""
    return plt.get_cmap("tab10")(algo_index(algo, 3) % 10)


MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def marker(algo: str) -> str:
    """A fixed, hollow-drawn marker shape per algorithm, so curves that coincide (two
    algorithms at 0 % everywhere) stay visible and tell apart."""
    return MARKERS[algo_index(algo, len(MARKERS) - len(ALGO_ORDER))]


def line_style(series, all_series) -> str:
    variants = sorted({v for a, v in all_series if a == series[0]})
    return STYLES[variants.index(series[1]) % len(STYLES)]


def save(fig, stem: Path, formats) -> list[Path]:
    out = []
    for ext in formats:
        path = stem.with_suffix(f".{ext}")
        fig.savefig(path, dpi=150, bbox_inches="tight",
                    metadata={"Date": None} if ext in ("svg", "pdf") else None)
        out.append(path)
    plt.close(fig)
    return out


def spider_chart(t: SpiderTable, stem: Path, formats) -> list[Path]:
    angles = np.linspace(0, 2 * np.pi, len(SPIDER_AXES), endpoint=False)
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="polar")
    for sr in t.series:
        vals = np.array([t.values[(sr, a)][0] for a in SPIDER_AXES], dtype=float)
        missing = [a for a, v in zip(SPIDER_AXES, vals) if not math.isfinite(v)]
        label = series_label(sr) + (f" (no data: {', '.join(missing)})" if missing else "")
        closed_a, closed_v = np.append(angles, angles[0]), np.append(vals, vals[0])
        c = colour(sr[0])
        ax.plot(closed_a, closed_v, line_style(sr, t.series), color=c, lw=1.8, label=label,
                marker="o", ms=4)
        if not missing:
            ax.fill(closed_a, closed_v, color=c, alpha=0.08)
    ax.set_xticks(angles)
    ax.set_xticklabels([a.replace(" ", "\n") for a in SPIDER_AXES])
    ax.set_ylim(0, 100)
    ax.set_yticks([25, 50, 75, 100])
    ax.set_yticklabels(["25", "50", "75", "100"], fontsize=7, color="grey")
    ax.set_title(f"Key metrics, budget={t.budget}", pad=18)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=8, frameon=False)
    return save(fig, stem, formats)


def wasserstein_chart(t: WassersteinTable, stem: Path, formats) -> list[Path]:
    """Per algorithm: W1 on state-action pairs (the paper's figure, solid) and on the
    observations alone (light), mean ± 1 SE over seeds; log scale when they span > 20x."""
    fig, ax = plt.subplots(figsize=(max(4.0, 1.3 * len(t.series) + 1.5), 3.6))
    width, shown = 0.38, []
    for i, sr in enumerate(t.series):
        for k, (summary, alpha, what) in enumerate(((t.summary, 1.0, "state-action"),
                                                    (t.obs_only, 0.35, "observation only"))):
            m, se, n = summary[sr]
            x = i + (k - 0.5) * width
            if not math.isfinite(m):
                ax.text(x, 0.5, "missing", ha="center", va="bottom", fontsize=7, rotation=90,
                        transform=ax.get_xaxis_transform())
                continue
            shown.append(m)
            ax.bar(x, m, width, color=colour(sr[0]), alpha=alpha, edgecolor="black", lw=0.5,
                   yerr=se if math.isfinite(se) else None, capsize=3,
                   hatch="//" if sr[1] else None)
            if k == 0:
                ax.annotate(f"n={n}", (x, m), xytext=(0, 3), textcoords="offset points",
                            ha="center", va="bottom", fontsize=7)
    if shown and min(shown) > 0 and max(shown) / min(shown) > 20:
        ax.set_yscale("log")
    ax.set_xticks(np.arange(len(t.series)))
    ax.set_xticklabels([series_label(sr) for sr in t.series], rotation=20, ha="right")
    ax.set_ylabel("W1 to expert (standardised)")
    ax.set_title(f"Wasserstein distance to the expert\n{ENV_TITLES.get(t.env, t.env)}, "
                 f"{t.demos} demos, budget={t.budget}")
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(facecolor="grey", edgecolor="black", label="state-action"),
                       Patch(facecolor="grey", alpha=0.35, edgecolor="black", label="observation only")],
              fontsize=7, frameon=False)
    ax.margins(y=0.15)
    return save(fig, stem, formats)


def learning_chart(curves: dict, metric: str, budget: str, stem: Path, formats) -> list[Path]:
    """`metric`: "ret" (return) or "succ" (success %)."""
    envs = sorted({e for e, _ in curves}, key=env_sort_key)
    demos = sorted({d for _, d in curves})
    all_series = sorted({sr for panel in curves.values() for sr in panel}, key=series_sort_key)
    fig, axes = plt.subplots(len(envs), len(demos), figsize=(max(5.5, 3.6 * len(demos)), 2.7 * len(envs)),
                             squeeze=False, sharex=True)
    for i, e in enumerate(envs):
        for j, d in enumerate(demos):
            ax = axes[i][j]
            panel = curves.get((e, d), {})
            for sr in all_series:
                if sr not in panel:
                    continue
                c = panel[sr]
                x, y = np.asarray(c["x"]), np.asarray(c[metric], dtype=float)
                se = np.nan_to_num(np.asarray(c[f"{metric}_se"], dtype=float))
                ax.plot(x, y, line_style(sr, all_series), color=colour(sr[0]), marker=marker(sr[0]),
                        ms=5, mfc="none", mew=1.1, label=series_label(sr))
                ax.fill_between(x, y - se, y + se, color=colour(sr[0]), alpha=0.15, lw=0)
            if not panel:
                ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
            n_txt = n_range(n for c in panel.values() for n in c["n"])
            n_txt = f", {n_txt}" if n_txt else ""
            ax.set_title(f"{ENV_TITLES.get(e, e)}, {d} demos{n_txt}", fontsize=9)
            if metric == "succ":
                ax.set_ylim(-5, 105)
            if i == len(envs) - 1:
                ax.set_xlabel("training progress (fraction of steps)")
            if j == 0:
                ax.set_ylabel("mean return" if metric == "ret" else "success %")
            ax.grid(alpha=0.3)
    found = {}
    for ax in axes.flat:  # one legend for all panels, in series order
        for h, lab in zip(*ax.get_legend_handles_labels()):
            found.setdefault(lab, h)
    handles = {series_label(sr): found[series_label(sr)] for sr in all_series
               if series_label(sr) in found}
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=min(6, len(handles)),
               frameon=False, bbox_to_anchor=(0.5, -0.02))
    what = "Return" if metric == "ret" else "Success rate"
    fig.suptitle(f"{what} per evaluation, mean ± 1 SE over seeds, budget={budget}")
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return save(fig, stem, formats)


def loss_chart(curves: dict, budget: str, stem: Path, formats) -> list[Path]:
    series = sorted(curves, key=series_sort_key)
    cols = min(3, len(series))
    rows = -(-len(series) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols, 2.9 * rows), squeeze=False)
    for ax in axes.flat[len(series):]:
        ax.set_visible(False)
    for ax, sr in zip(axes.flat, series):
        keys = set()
        panels = sorted(curves[sr], key=lambda p: (env_sort_key(p[0]), p[1]))
        for k, (e, d) in enumerate(panels):
            key, x, y, n = curves[sr][(e, d)]
            keys.add(key)
            ax.plot(x, y, STYLES[k % len(STYLES)], color=plt.get_cmap("viridis")(k / max(len(panels), 2)),
                    lw=1.2, label=f"{ENV_TITLES.get(e, e)}, {d} demos (n={n})")
        if all(np.all(y > 0) for _, _, y, _ in curves[sr].values()):
            ax.set_yscale("log")
        ax.set_title(f"{series_label(sr)}: {', '.join(sorted(keys))}", fontsize=9)
        ax.set_xlabel("training progress (fraction of steps)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, frameon=False)
    fig.suptitle(f"Training loss (CSV logs), mean over seeds, budget={budget}")
    fig.tight_layout()
    return save(fig, stem, formats)


def cell_label(cell, cells) -> str:
    """A line's name within one algorithm's panel: its noise level, and its demo count when
    the panel has several."""
    env, demos = cell
    name = ENV_TITLES.get(env, env)
    return name if len({d for _, d in cells}) == 1 else f"{name}, {demos} demos"


def cell_styles(cells) -> dict:
    return {c: STYLES[k % len(STYLES)] for k, c in enumerate(cells)}


def n_range(ns) -> str:
    """`n=3` or `n=1-3` for the seed counts behind a panel's lines ("" without any)."""
    ns = sorted(set(ns))
    return "" if not ns else f"n={ns[0]}" if len(ns) == 1 else f"n={ns[0]}-{ns[-1]}"


def seed_counts(cells: dict, key: str) -> str:
    return n_range(keys[key][2] for keys in cells.values() if key in keys)


def heldout_chart(curves: dict, budget: str, stem: Path, formats) -> list[Path]:
    """Held-out action error against training progress: one column per algorithm, position
    (m/s) above rotation (rad); one line per noise level and demo count, each beside its own
    mean-action baseline (grey, same line style): the levels' data and baselines differ."""
    series = [sr for sr in sorted(curves, key=series_sort_key)
              if any("val/pos_err" in keys for keys in curves[sr].values())]
    fig, axes = plt.subplots(2, max(1, len(series)), figsize=(3.2 * max(1, len(series)), 5.4),
                             squeeze=False)
    for j, sr in enumerate(series):
        cells = {c: keys for c, keys in curves[sr].items() if "val/pos_err" in keys}
        style = cell_styles(cells)
        for i, (part, unit) in enumerate((("pos", "m/s"), ("rot", "rad"))):
            ax = axes[i][j]
            for cell, keys in cells.items():
                x, y, _ = keys[f"val/{part}_err"]
                ax.plot(x, y, style[cell], marker=marker(sr[0]), ms=4, mfc="none", color=colour(sr[0]),
                        label=cell_label(cell, cells))
                if f"val/baseline_{part}_err" in keys:
                    bx, by, _ = keys[f"val/baseline_{part}_err"]
                    ax.plot(bx, by, style[cell], color="grey", lw=1)
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"{series_label(sr)} ({seed_counts(cells, 'val/pos_err')})", fontsize=9)
                ax.legend(fontsize=7, frameon=False)
            else:
                ax.set_xlabel("training progress (fraction of steps)")
            if j == 0:
                ax.set_ylabel(f"held-out {'velocity' if part == 'pos' else 'rotation'} error ({unit})")
    fig.suptitle(f"Held-out action error of the executed action (grey: the mean-action "
                 f"predictor), mean over seeds, budget={budget}")
    fig.tight_layout()
    return save(fig, stem, formats)


# what each algorithm's diagnostics panel shows (keys its evaluations record), in order
DIAGNOSTICS = {
    "gail": ["train/disc_expert_acc", "train/disc_policy_acc", "val/disc_expert_acc",
             "train/log_std_mean", "train/kl", "train/trpo_accepted", "train/reward_mean"],
    "ibc": ["val/rank_median", "val/top1", "val/langevin_drop", "val/energy_gap",
            "val/argmin_below_expert", "val/loss", "train/nce"],
    "diffusion": ["val/denoise_t0", "val/denoise_t10", "val/denoise_t50", "val/denoise_t99",
                  "val/ddpm_pos_err", "val/ddim_pos_err", "val/ddpm_rot_err", "val/ddim_rot_err"],
    "act": ["val/l1", "val/kl", "train/l1", "train/kl"],
    "bc": ["val/loss", "val/baseline_loss", "val/log_std_mean", "train/nll"],
    "dagger": ["val/loss", "val/baseline_loss", "val/log_std_mean", "train/nll"],
}


def diagnostics_chart(curves: dict, budget: str, stem: Path, formats) -> list[Path]:
    """Each algorithm's learning diagnostics (`DIAGNOSTICS`) at its evaluations: one row per
    algorithm, one small panel per quantity (their units differ), one line per noise level
    and demo count."""
    rows = []
    for sr in sorted(curves, key=series_sort_key):
        present = {k for keys in curves[sr].values() for k in keys}
        keys = [k for k in DIAGNOSTICS.get(sr[0], []) if k in present]
        if keys:
            rows.append((sr, keys))
    cols = max((len(keys) for _, keys in rows), default=1)
    fig, axes = plt.subplots(max(1, len(rows)), cols, figsize=(2.6 * cols, 2.3 * max(1, len(rows))),
                             squeeze=False)
    for ax in axes.flat:
        ax.set_visible(False)
    for i, (sr, keys) in enumerate(rows):
        cells = curves[sr]
        style = cell_styles(cells)
        for j, key in enumerate(keys):
            ax = axes[i][j]
            ax.set_visible(True)
            for cell, values in cells.items():
                if key in values:
                    x, y, _ = values[key]
                    ax.plot(x, y, style[cell], marker=marker(sr[0]), ms=3.5, mfc="none",
                            color=colour(sr[0]), label=cell_label(cell, cells))
            ax.set_title(f"{series_label(sr)}: {key}", fontsize=7)
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.legend(fontsize=6, frameon=False)
    fig.suptitle(f"Learning diagnostics at each evaluation, mean over seeds, budget={budget}")
    fig.tight_layout()
    return save(fig, stem, formats)
