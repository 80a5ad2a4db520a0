"""The paper's tables and figures regenerated from the logged runs of `train.py`.

    python -m sweeps.report                                   # runs=outputs/runs out=outputs/report
    python -m sweeps.report runs=[outputs/runs,outputs/runs8] out=outputs/report_all
    python -m sweeps.report bootstrap.resamples=10000 wasserstein.samples=4000
    python -m sweeps.report runs=results docs=[README.md,docs/results.md]   # refill their tables

Reads every run directory under `runs` (`sweeps.runs`: results.json, config.yaml,
best_rollouts.npz and the CSV logs) and writes, per budget (runs of different budgets never
meet in a table): Table II (noise x demo count, normalised return mean +- 1 SE over seeds,
with raw return and success rate and their bootstrap CIs), Table III (sensitivity), the spider
chart of the paper's five metrics, the Wasserstein distances to the expert, learning curves
and training-loss curves (`sweeps.report_tables`, `sweeps.report_figures`); then one
`index.html` and `report.md` that show them all and say how the numbers are made.

Runs with policy videos (`video.py`) get their PNG strips shown and their mp4s linked.
`docs` names Markdown files whose generated blocks (a begin line naming one of the report's
tables, e.g. `tables/glance.md`, and an end line) are replaced by those tables once the report
is complete, so a page's table is the report's and cannot go stale.

Output: `out/index.html`, `out/report.md`, `out/tables/*.{csv,md,tex}`,
`out/figures/*.{png,svg}`, `out/videos/`. Everything is written into a temporary folder beside `out` and
swapped in only when complete, so an existing report is never damaged; a folder without
finished runs is an error (exit 2) that writes nothing. Only a folder this tool made (its
`.made-by` marker) or an empty one is replaced; any other `out` is refused. A run whose
files do not read is named on stderr and left out; the others are reported.
"""
from __future__ import annotations

import html
import logging
import os
import re
import shutil
from pathlib import Path

from bimanual import cli  # (first: headless rendering, quiet logging)

from omegaconf import DictConfig, OmegaConf  # noqa: E402

from bimanual.config import CONF_ROOT  # noqa: E402
from bimanual.files import (NotOurs, atomic_dir, check_replaceable, mark_made_by,  # noqa: E402
                            sweep_temporaries, write_text_atomic)

REPORT_TOOL = "sweeps.report"
from sweeps import report_tables as tables  # noqa: E402
from sweeps.runs import Run, RunsError, Scan, find_runs  # noqa: E402

log = logging.getLogger("report")
BUDGET_ORDER = ("paper", "cpu", "smoke")

HOW = [
    "**Which runs are which.** A run with a `sensitivity` record is a row of a sensitivity "
    "design (Table III); else one with a `study` is a hyperparameter-search trial (only the "
    "hyperparameter-tolerance metric); every other finished run is a training run (Table II, "
    "curves, Wasserstein, the other spider metrics). Unfinished and failed runs are counted "
    "and listed at the end but enter no number.",
    "**Cells.** Runs share a cell only with the same budget, algorithm, env, demo count and "
    "variant. The variant is every task override that is not part of the protocol (all but "
    "algo, env, demos, seed, experiment, budget, threads, progress, device, logger, `data.*`, "
    "`hydra.*`, the search group and `sensitivity.row`) plus `run_tag`; it is shown in brackets "
    "after the algorithm. Runs written before overrides were recorded get their variant from "
    "`run_tag` only. Each cell states its n; a cell without runs says *missing* and is never "
    "filled in.",
    "**Normalisation (Tables II and III).** As the paper, returns are standardised over all "
    "tagged rollouts (the rollouts of each run's best evaluation) of all algorithms: one pool "
    "per table and budget, over every algorithm, variant, env and demo count of that table. "
    "z = (R - pool mean) / pool std (population std). The expert's episodes are not in the "
    "pool (they would outweigh the runs: 200 episodes against 10 rollouts a run); the expert "
    "row is scored with the pool's statistics. A cell is the mean over seeds of each run's mean "
    "z, ± 1 SE over seeds (n/a for a single run); the expert's cell is over its first N "
    "episodes (\"the first nt expert trajectories\"), which are all successful since the "
    "datasets keep successful episodes only.",
    "**Oracle-taught algorithms.** DAgger learns from the oracle, not from demos: the protocol "
    "runs it at the largest demo count only, and its row is replicated into the other demo "
    "counts, marked † with the count it comes from.",
    "**Bootstrap.** Raw return and success rate are means over seeds with percentile-bootstrap "
    "95% CIs: the per-run values resampled with replacement, resample count and generator seed "
    "from conf/report/config.yaml (n/a for a single run).",
    "**Spider metrics (paper §VI), per algorithm and variant, each in [0, 100].** Hyperparameter "
    "tolerance: mean % success of the best evaluations of all search trials of the algorithm "
    "in the budget. Noise tolerance: % success of all tagged rollouts in low and high noise. "
    "Performance: % success of all tagged rollouts in zero noise over all demo counts. Compute "
    "efficiency: -log of the mean seconds to reach the selected policy (training wall up to "
    "the best evaluation plus the evaluations up to it; runs without per-evaluation training "
    "wall time prorate their total by step), scaled linearly across the algorithms shown "
    "(slowest 0, fastest 100; a single algorithm, or equal times, gets 100). Training "
    "stability: 100 × (1 - f), f = the fraction of evaluation intervals, pooled over the runs, "
    "in which the mean return goes from positive to negative. A metric without runs is a gap.",
    "**Wasserstein.** W1 between each best policy's state-action pairs and the expert's, on "
    "features centred on the mean of the two samples together and divided by their pooled "
    "population std (so a feature the expert hardly varies cannot dominate), at most "
    "`wasserstein.samples` pairs per side drawn uniformly with a fixed seed, uniform weights, exact OT (POT `ot.emd2` with "
    "`ot.dist(..., metric=\"euclidean\")`). Chunked policies (ACT, Diffusion) contribute one "
    "pair per chunk: the newest observation with the first executed action, as the authors' "
    "reference implementation pairs them; "
    "the expert and the other policies one pair per control step.",
    "**Learning curves.** Mean return and success rate of each evaluation, mean ± 1 SE over "
    "seeds, against training progress (the evaluation's step over the run's last one). "
    "Training loss: the algorithm's loss from its CSV logs, mean over seeds.",
]


# ------------------------------------------------------------------------------- page
class Page:
    """Blocks rendered both as Markdown (report.md) and as HTML (index.html)."""

    def __init__(self, out: Path):
        self.out, self.blocks, self.files = out, [], []

    def heading(self, text: str, level: int = 2):
        self.blocks.append(("h", level, text))

    def para(self, text: str):
        self.blocks.append(("p", text))

    def bullets(self, items: list[str]):
        self.blocks.append(("ul", items))

    def grid(self, grid: tables.Grid):
        self.blocks.append(("grid", grid))

    def links(self, paths: list[Path]):
        self.files += paths
        self.blocks.append(("links", [p.relative_to(self.out).as_posix() for p in paths]))

    def figure(self, paths: list[Path], caption: str):
        self.files += paths
        rel = [p.relative_to(self.out).as_posix() for p in paths]
        self.blocks.append(("figure", rel, caption))

    @staticmethod
    def _html_inline(text: str) -> str:
        """Markdown's **bold**, *emphasis* and `code` (code spans are taken literally)."""
        out = []
        for k, part in enumerate(re.split(r"`([^`]*)`", text)):
            t = html.escape(part)
            if k % 2:
                out.append(f"<code>{t}</code>")
                continue
            t = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", t)
            out.append(re.sub(r"\*(.+?)\*", r"<em>\1</em>", t))
        return "".join(out)

    def markdown(self) -> str:
        out = []
        for b in self.blocks:
            if b[0] == "h":
                out.append("#" * b[1] + " " + b[2] + "\n")
            elif b[0] == "p":
                out.append(b[1] + "\n")
            elif b[0] == "ul":
                out.append("\n".join(f"- {i}" for i in b[1]) + "\n")
            elif b[0] == "grid":
                out.append(f"*{b[1].caption}*\n\n" + b[1].markdown())
            elif b[0] == "links":
                out.append("Files: " + ", ".join(f"[{Path(p).name}]({p})" for p in b[1]) + "\n")
            elif b[0] == "figure":
                img = next((p for p in b[1] if p.endswith(".png")), b[1][0])
                out.append(f"![{b[2]}]({img})\n\n*{b[2]}* (" +
                           ", ".join(f"[{Path(p).suffix[1:]}]({p})" for p in b[1]) + ")\n")
        return "\n".join(out)

    def html(self, title: str) -> str:
        body = []
        for b in self.blocks:
            if b[0] == "h":
                body.append(f"<h{b[1]}>{html.escape(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                body.append(f"<p>{self._html_inline(b[1])}</p>")
            elif b[0] == "ul":
                body.append("<ul>" + "".join(f"<li>{self._html_inline(i)}</li>" for i in b[1]) + "</ul>")
            elif b[0] == "grid":
                body.append(f"<figure class='table'><figcaption>{html.escape(b[1].caption)}"
                            f"</figcaption>{b[1].html()}</figure>")
            elif b[0] == "links":
                body.append("<p class='files'>Files: " + ", ".join(
                    f"<a href='{html.escape(p)}'>{html.escape(Path(p).name)}</a>" for p in b[1]) + "</p>")
            elif b[0] == "figure":
                img = next((p for p in b[1] if p.endswith(".svg")), b[1][0])
                alts = ", ".join(f"<a href='{html.escape(p)}'>{html.escape(Path(p).suffix[1:])}</a>"
                                 for p in b[1])
                body.append(f"<figure><img src='{html.escape(img)}' alt='{html.escape(b[2])}'>"
                            f"<figcaption>{html.escape(b[2])} ({alts})</figcaption></figure>")
        return (f"<!doctype html>\n<html lang='en'><head><meta charset='utf-8'>"
                f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
                + "\n".join(body) + "\n</body></html>\n")


CSS = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;line-height:1.4}"
       "table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}"
       "td,th{border:1px solid #ccc;padding:3px 6px;text-align:left}th{background:#eee}"
       "figure{margin:1em 0}figure img{max-width:100%}figcaption{font-size:0.85em;color:#333}"
       ".files{font-size:0.85em}code{background:#f4f4f4}")


# ----------------------------------------------------------------------------- report
def safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-") or "x"


def budget_sort_key(b: str):
    return (BUDGET_ORDER.index(b) if b in BUDGET_ORDER else len(BUDGET_ORDER), b)


def settings_from(cfg: DictConfig) -> tables.Settings:
    """The typed settings; impossible values fail here, naming the key."""
    if int(cfg.bootstrap.resamples) < 1:
        raise RunsError(f"bootstrap.resamples={cfg.bootstrap.resamples} must be >= 1")
    if not 0 < float(cfg.bootstrap.level) < 1:
        raise RunsError(f"bootstrap.level={cfg.bootstrap.level} must lie in (0, 1), e.g. 0.95")
    if int(cfg.wasserstein.samples) < 1:
        raise RunsError(f"wasserstein.samples={cfg.wasserstein.samples} must be >= 1")
    if int(cfg.videos.per_run) < 0:
        raise RunsError(f"videos.per_run={cfg.videos.per_run} must be >= 0 (0 shows none)")
    bad = [f for f in cfg.figures.formats if str(f) not in ("png", "svg", "pdf")]
    if bad:
        raise RunsError(f"figures.formats has {bad}; valid: png, svg, pdf")
    return tables.Settings(resamples=int(cfg.bootstrap.resamples), level=float(cfg.bootstrap.level),
                           seed=int(cfg.seed), w_env=str(cfg.wasserstein.env),
                           w_demos=None if cfg.wasserstein.demos is None else int(cfg.wasserstein.demos),
                           w_samples=int(cfg.wasserstein.samples))


def write_budget(page: Page, runs: list[Run], budget: str, s: tables.Settings, formats,
                 echo: list[str]) -> None:
    from sweeps import report_figures as figs

    tdir, fdir = page.out / "tables", page.out / "figures"
    b = safe(budget)
    page.heading(f"budget={budget}")
    if budget != "paper":
        page.para(f"Runs at budget={budget}: reduced training budgets, never the paper's setting.")

    noise = tables.noise_table(runs, s)
    if noise:
        norm, raw = tables.noise_grids(noise)
        page.heading("Table II: noise analysis", 3)
        page.grid(norm)
        page.grid(raw)
        for note in noise.notes:
            page.para(note)
        md = tdir / f"noise_{b}.md"
        md.write_text(f"{norm.caption}\n\n{norm.markdown()}\n{raw.caption}\n\n{raw.markdown()}")
        tex = tdir / f"noise_{b}.tex"
        tex.write_text(norm.latex())
        csv = tables.write_csv(tdir / f"noise_{b}.csv", tables.noise_records(noise), tables.CSV_FIELDS)
        page.links([csv, md, tex])
        echo += [norm.caption, norm.markdown()]

    per_eval = tables.evaluation_rows(runs)
    if per_eval:
        grid = tables.evaluation_grid(per_eval, budget)
        page.heading("Every evaluation of every run", 3)
        page.grid(grid)
        md = tdir / f"evaluations_{b}.md"
        md.write_text(tables.captioned_markdown(grid))
        per_run = ("successes", "returns", "velocity_errors", "velocity_baselines",
                   "other_successes", "batch_successes", "batch_returns", "action_changes")
        flat = [dict({k: v for k, v in r.items() if k not in per_run}, eval_index=k + 1,
                     success_pct=r["successes"][k], return_mean=r["returns"][k],
                     velocity_error=r["velocity_errors"][k],
                     velocity_baseline=r["velocity_baselines"][k],
                     other_mode_success_pct=r["other_successes"][k],
                     batch_success_pct=r["batch_successes"][k],
                     batch_return=r["batch_returns"][k],
                     action_change=r["action_changes"][k])
                for r in per_eval for k in range(len(r["successes"]))]
        page.links([tables.write_csv(tdir / f"evaluations_{b}.csv", flat), md])
        echo += [grid.caption, grid.markdown()]
        learning = tables.learning_grid(per_eval, budget)
        page.heading("Learning at every evaluation: return and held-out error", 3)
        page.grid(learning)
        md = tdir / f"learning_{b}.md"
        md.write_text(tables.captioned_markdown(learning))
        page.links([md])
        modes = tables.modes_grid(per_eval, budget)
        if modes is not None:
            page.heading("Both action modes and the training collections at every evaluation", 3)
            page.grid(modes)
            md = tdir / f"modes_{b}.md"
            md.write_text(tables.captioned_markdown(modes))
            page.links([md])
        jumps = tables.action_change_grid(per_eval, budget)
        if jumps is not None:
            page.heading("Step-to-step action change at every evaluation, beside the demos'", 3)
            page.grid(jumps)
            md = tdir / f"action_change_{b}.md"
            md.write_text(tables.captioned_markdown(jumps))
            page.links([md])

    sens = tables.sensitivity_table(runs, s)
    if sens:
        grid = tables.sensitivity_grid(sens)
        page.heading("Table III: hyperparameter sensitivity", 3)
        page.grid(grid)
        md = tdir / f"sensitivity_{b}.md"
        md.write_text(f"{grid.caption}\n\n{grid.markdown()}")
        tex = tdir / f"sensitivity_{b}.tex"
        tex.write_text(grid.latex())
        csv = tables.write_csv(tdir / f"sensitivity_{b}.csv", tables.sensitivity_records(sens),
                               tables.CSV_FIELDS + ("design_rows_done", "design_rows"))
        page.links([csv, md, tex])
        echo += [grid.caption, grid.markdown()]

    spider = tables.spider_table(runs)
    if spider:
        page.heading("Key metrics (spider chart)", 3)
        grid = tables.spider_grid(spider)
        page.figure(figs.spider_chart(spider, fdir / f"spider_{b}", formats), grid.caption)
        page.grid(grid)
        csv = tables.write_csv(tdir / f"spider_{b}.csv", tables.spider_records(spider))
        md = tdir / f"spider_{b}.md"
        md.write_text(f"{grid.caption}\n\n{grid.markdown()}")
        page.links([csv, md])
        echo += [grid.caption, grid.markdown()]

    w = tables.wasserstein_table(runs, s, progress=lambda r: log.info("wasserstein: %s", r.path))
    if w and not any(r["policy_pairs"] for r in w.per_run):
        # no run could be compared (a fresh clone has records, not the expert datasets): one
        # line naming what makes the data, never an empty figure
        missing = sorted({r["note"] for r in w.per_run})
        scenes = sorted({Path(r.dataset).parts[-3] for r in runs if r.dataset
                         and len(Path(r.dataset).parts) >= 4 and r.env == w.env})
        scene = f" scene={scenes[0]}" if len(scenes) == 1 else ""
        line = (f"Wasserstein distance to the expert ({w.env}, {w.demos} demos): left out, "
                f"{'; '.join(missing)}. The expert's state-action pairs come from its dataset: "
                f"`python -m bimanual.demos env={w.env}{scene} n={max(w.demos, 200)}` makes it.")
        page.para(line)
        echo.append(line)
        w = None
    if w:
        page.heading("Wasserstein distance to the expert", 3)
        grid = tables.wasserstein_grid(w, s)
        page.figure(figs.wasserstein_chart(w, fdir / f"wasserstein_{b}", formats), grid.caption)
        page.grid(grid)
        csv = tables.write_csv(tdir / f"wasserstein_{b}.csv", w.per_run)
        md = tdir / f"wasserstein_{b}.md"
        md.write_text(f"{grid.caption}\n\n{grid.markdown()}")
        page.links([csv, md])
        echo += [grid.markdown()]

    curves = tables.learning_curves(runs)
    if curves:
        page.heading("Learning curves", 3)
        for metric, what in (("ret", "return"), ("succ", "success")):
            paths = figs.learning_chart(curves, metric, budget, fdir / f"learning_{what}_{b}", formats)
            page.figure(paths, f"Mean {what} per evaluation against training progress, mean ± 1 SE "
                               f"over seeds (n seeds in each panel's title), budget={budget}.")
        records = [dict(budget=budget, env=e, demos=d, algorithm=sr[0], variant=sr[1], eval_index=k,
                        progress=c["x"][k], return_mean=c["ret"][k], return_se=c["ret_se"][k],
                        success_pct=c["succ"][k], success_se=c["succ_se"][k], n=c["n"][k])
                   for (e, d), panel in sorted(curves.items()) for sr, c in panel.items()
                   for k in range(len(c["x"]))]
        page.links([tables.write_csv(tdir / f"learning_{b}.csv", records)])
    records = tables.record_curves(runs)
    if any("val/pos_err" in keys for cells in records.values() for keys in cells.values()):
        page.heading("Held-out validation and learning diagnostics", 3)
        page.figure(figs.heldout_chart(records, budget, fdir / f"heldout_{b}", formats),
                    f"Error of the action each policy would execute on held-out expert "
                    f"transitions (the validation split) against the expert's, velocity part (m/s) "
                    f"and rotation part (rad, geodesic angle), beside the mean-action predictor "
                    f"(grey, in its policy's line style); one line per noise level and demo "
                    f"count, mean over seeds, budget={budget}.")
        page.figure(figs.diagnostics_chart(records, budget, fdir / f"diagnostics_{b}", formats),
                    f"Each algorithm's learning diagnostics at its evaluations (val/: on held-out "
                    f"data; train/: the latest training log), one line per noise level and "
                    f"demo count, mean over seeds, budget={budget}.")
        flat = [dict(budget=budget, algorithm=sr[0], variant=sr[1], env=e, demos=d, key=key,
                     progress=float(x[i]), value=float(y[i]), n=n)
                for sr, cells in sorted(records.items()) for (e, d), keys in cells.items()
                for key, (x, y, n) in keys.items() for i in range(len(x))]
        page.links([tables.write_csv(tdir / f"records_{b}.csv", flat)])
    losses = tables.loss_curves(runs)
    if not losses and any(r.kind == "training" for r in runs):
        line = ("Training loss: left out, no run here has its CSV logs (records keep results, "
                "not logs); `python -m sweeps.report runs=outputs/runs` on the machine that "
                "trained them draws it.")
        page.para(line)
        echo.append(line)
    if losses:
        paths = figs.loss_chart(losses, budget, fdir / f"training_loss_{b}", formats)
        page.figure(paths, f"Training loss from the runs' CSV logs (the first of train/loss, "
                           f"train/nll, train/disc_loss each algorithm logs), mean over seeds, "
                           f"budget={budget}.")


ROLLOUT_FILE = re.compile(r"rollout(\d+)_return(-?[\d.]+)_(success|fail)_strip\.png")


def policy_videos(page: Page, runs: list[Run], per_run: int) -> None:
    """The PNG strips `video.py` wrote under each run's `videos/`, copied in beside their
    mp4s (copied too, so the report can be moved or shared whole)."""
    found = []
    for r in sorted(runs, key=lambda r: (budget_sort_key(r.budget), r.algorithm, r.variant, r.env,
                                         r.demos, r.seed)):
        named = [(m, p) for p in (r.path / "videos").glob("*_strip.png")
                 if (m := ROLLOUT_FILE.fullmatch(p.name))]
        strips = sorted(named, key=lambda mp: int(mp[0][1]))[:per_run]  # in rollout order
        if strips:
            found.append((r, strips))
    if not found:
        if runs:
            page.para("Policy videos: left out, no run here has any; "
                      "`python video.py run=<run dir>` films one.")
        return
    page.heading("Policy videos")
    page.para(f"Evaluation rollouts recorded with `python video.py run=<run dir>` (or "
              f"`eval.video=true`), at most {per_run} per run: four frames from first to last "
              f"control step, and the whole rollout as mp4.")
    for k, (r, strips) in enumerate(found):
        dest = page.out / "videos" / f"{k:03d}-{safe(f'{r.algorithm}-{r.env}-demos{r.demos}-seed{r.seed}')}"
        dest.mkdir(parents=True)
        variant = f" [{r.variant}]" if r.variant else ""
        for match, png in strips:
            i, ret, outcome = match.groups()
            files = [Path(shutil.copy2(png, dest / png.name))]
            mp4 = png.with_name(png.name.removesuffix("_strip.png") + ".mp4")
            if mp4.exists():
                files.append(Path(shutil.copy2(mp4, dest / mp4.name)))
            page.figure(files, f"{r.algorithm.upper()}{variant}, {r.env}, {r.demos} demos, seed "
                               f"{r.seed}, budget={r.budget}: rollout {i}, return {ret}, {outcome} "
                               f"({r.path})")


def runs_listing(page: Page, scan: Scan) -> None:
    page.heading("Runs")
    page.para(scan.summary() + ".")
    records = [dict(status="finished", kind=r.kind, budget=r.budget, algorithm=r.algorithm,
                    variant=r.variant, env=r.env, demos=r.demos, seed=r.seed,
                    best_return=r.best["return_mean"], best_success=r.best["success_rate"],
                    best_eval_index=r.best_index, evaluations=len(r.evaluations),
                    overrides_recorded=r.overrides_recorded, study=r.study or "",
                    trial="" if r.trial is None else r.trial,
                    design_row=(r.sensitivity or {}).get("row", ""), path=str(r.path), detail="")
               for r in scan.runs]
    records += [dict(status=i.status, path=str(i.path), detail=i.detail) for i in scan.incomplete]
    records += [dict(status="duplicate (ignored)", path=str(a), detail=f"same cell and seed as {b}")
                for a, b in scan.duplicates]
    fields = list(records[0].keys())
    csv = tables.write_csv(page.out / "tables" / "runs.csv", records, fields)
    page.links([csv])
    problems = [[i.status, str(i.path), i.detail] for i in scan.incomplete]
    problems += [["duplicate (ignored)", str(a), f"same cell and seed as {b}"] for a, b in scan.duplicates]
    if problems:
        page.grid(tables.Grid(["status", "run directory", "detail"], problems,
                              "Run directories that enter no number."))
    old = [[str(r.path), r.budget, r.algorithm, r.variant or "(protocol)"]
           for r in scan.runs if not r.overrides_recorded]
    if old:
        page.grid(tables.Grid(["run directory", "budget", "algorithm", "variant (from run_tag)"], old,
                              "Runs written before results.json recorded their overrides: their "
                              "variant comes from run_tag alone."))


# A generated block of a Markdown file: the begin line names the report's table that fills it.
BEGIN = "<!-- generated by sweeps.report:"
END = "<!-- end of the generated table -->"
BLOCK = re.compile(rf"({re.escape(BEGIN)} (tables/[\w.-]+\.md) -->\n)"
                   rf"((?:(?!{re.escape(BEGIN)}).)*?)({re.escape(END)})", re.S)


def generated_blocks(text: str) -> dict[str, str]:
    """{table name (tables/<file>.md): the block's current text} of one Markdown file; an
    error when a begin line has no end line before the next block (nothing would be safe
    to replace)."""
    blocks = list(BLOCK.finditer(text))
    if len(blocks) != text.count(BEGIN) or len(blocks) != text.count(END):
        raise RunsError(f"a generated block is not closed: every line '{BEGIN} tables/<table>.md "
                        f"-->' needs its own '{END}' after it, before the next block")
    return {m.group(2): m.group(3) for m in blocks}


def refilled(doc: Path, tables_dir: Path) -> str:
    """`doc`'s text with every generated block replaced by the report's table it names
    (`tables_dir` holds tables/); an error when a name has no table."""
    text = doc.read_text()
    missing = [n for n in generated_blocks(text) if not (tables_dir / n).exists()]
    if missing:
        raise RunsError(f"{doc} asks for {', '.join(missing)}, which this report would not write "
                        f"(no runs of that budget?): no file was changed")
    return BLOCK.sub(lambda m: m.group(1) + (tables_dir / m.group(2)).read_text() + m.group(4), text)


def docs_to_fill(cfg: DictConfig) -> list[Path]:
    """The `docs` setting as paths, each checked to hold a generated block."""
    docs = cfg.get("docs") or []
    docs = [Path(str(d)) for d in (docs if OmegaConf.is_list(docs) or isinstance(docs, list) else [docs])]
    for doc in docs:
        if not doc.is_file() or not generated_blocks(doc.read_text()):
            raise RunsError(f"docs: {doc} is not a Markdown file with a generated block (the "
                            f"lines '{BEGIN} tables/glance.md -->' and '{END}' around the "
                            f"table); e.g. docs=[README.md,docs/results.md]")
        if not os.access(doc, os.W_OK) or not os.access(doc.parent, os.W_OK):
            raise RunsError(f"docs: {doc} (or its folder) is not writable: nothing would be refilled")
    return docs


def glance(runs: list[Run], s: tables.Settings, paper: dict) -> tables.Grid | None:
    """The results-at-a-glance table (the README's), from every budget's Table II."""
    budgets = sorted({r.budget for r in runs}, key=budget_sort_key)
    noise = [t for b in budgets if (t := tables.noise_table([r for r in runs if r.budget == b], s))]
    return tables.glance_grid(noise, paper) if noise else None


def build_report(cfg: DictConfig, out: Path) -> list[str]:
    """Write the whole report into `out` (an empty folder); returns the lines to print."""
    s = settings_from(cfg)
    roots = cfg.runs if OmegaConf.is_list(cfg.runs) else [cfg.runs]
    scan = find_runs([str(r) for r in roots], skip=Path(str(cfg.out)))
    if not scan.runs:
        raise RunsError(f"no finished runs under {', '.join(map(str, roots))} ({scan.summary()}): "
                        f"nothing to report. Pass runs=<folder of train.py run directories>")
    formats = [str(f) for f in cfg.figures.formats]
    (out / "tables").mkdir(parents=True)
    (out / "figures").mkdir()
    page = Page(out)
    page.heading("bimanual: tables and figures from the logged runs", 1)
    page.para(f"Runs from: {', '.join(f'`{r}`' for r in roots)}. {scan.summary()}.")
    page.para(f"Settings: bootstrap {s.resamples} resamples ({100 * s.level:.0f}% percentile CIs), "
              f"seed {s.seed}; Wasserstein {s.w_env}, demos "
              f"{'largest' if s.w_demos is None else s.w_demos}, up to {s.w_samples} pairs per side.")
    page.heading("How the numbers are made")
    page.bullets(HOW)
    echo = [scan.summary()]
    budgets = sorted({r.budget for r in scan.runs}, key=budget_sort_key)
    grid = glance(scan.runs, s, OmegaConf.to_container(cfg.paper))
    if grid:
        page.heading("Results at a glance")
        page.grid(grid)
        (out / "tables" / "glance.md").write_text(grid.markdown())
        page.links([out / "tables" / "glance.md"])
        echo += [grid.caption, grid.markdown()]
    for budget in budgets:
        write_budget(page, [r for r in scan.runs if r.budget == budget], budget, s, formats, echo)
    policy_videos(page, scan.runs, int(cfg.videos.per_run))
    runs_listing(page, scan)
    (out / "report.md").write_text(page.markdown())
    (out / "index.html").write_text(page.html("bimanual report"))
    return echo


def report(cfg: DictConfig) -> Path:
    out = Path(str(cfg.out))
    try:  # only a report this tool made (its marker) is ever replaced
        check_replaceable(out, REPORT_TOOL)
    except NotOurs as err:
        raise RunsError(str(err)) from None
    docs = docs_to_fill(cfg)  # checked before the report is built: a typo costs no report
    out.parent.mkdir(parents=True, exist_ok=True)
    # half-built reports of killed runs (an hour old: another machine may be writing one)
    sweep_temporaries(out.parent, out.name, min_age_s=3600)
    # the whole report is built beside `out`, then swapped in: an old report stays as it was
    # until the new one is complete (one atomic exchange where the OS offers it)
    with atomic_dir(out, replace=True) as tmp:
        mark_made_by(tmp, REPORT_TOOL)
        echo = build_report(cfg, tmp)
        texts = {doc: refilled(doc, tmp) for doc in docs}  # an error here keeps the old report
    for doc, text in texts.items():
        write_text_atomic(doc, text)
        echo.append(f"{doc}: refilled {', '.join(generated_blocks(text))}")
    print("\n".join(echo))
    print(f"report: {out / 'index.html'}")
    return out


@cli.hydra_entry(CONF_ROOT / "report", "python -m sweeps.report", __doc__)
def main(cfg: DictConfig) -> None:
    cli.run_task(report, cfg)  # RunsError, bad settings: one line, nothing replaced


if __name__ == "__main__":
    main()
