"""sweeps.report end to end on real tiny runs, and its numbers on hand-computed inputs."""
import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from bimanual.video import frame_strip, write_png, write_video
from sweeps import metrics
from sweeps.report_tables import Settings, noise_table, spider_table
from sweeps.runs import chunk_rows, find_runs, variant_of

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, WANDB_MODE="disabled", MUJOCO_GL="egl")
FIGURES = ("spider", "wasserstein", "learning_return", "learning_success", "training_loss", "heldout",
           "diagnostics")


def report(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "sweeps.report", "bootstrap.resamples=200",
                           "wasserstein.samples=300", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two real smoke runs of the noise-table multirun, one failed and one unfinished job."""
    tmp = tmp_path_factory.mktemp("report-runs")
    r = subprocess.run([sys.executable, str(ROOT / "train.py"), "-m", "experiment=[smoke,noise_table]",
                        "algo=bc", "env=zero_noise", "demos=2", "seed=0,1", "progress=false",
                        f"data.root={tmp}/data/ds", f"data.originals={tmp}/data/orig",
                        f"hydra.sweep.dir={tmp}/sweep"], cwd=ROOT, env=ENV, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    sweep = tmp / "sweep"
    results = [json.loads(p.read_text()) for p in sweep.rglob("results.json")]
    assert sorted(r["seed"] for r in results) == [0, 1]
    assert all(r["experiment"] == "[smoke,noise_table]" for r in results)
    seed0 = next(p.parent for p in sweep.rglob("results.json")
                 if json.loads(p.read_text())["seed"] == 0)
    frames = [np.full((8, 12, 3), 40 * t, dtype=np.uint8) for t in range(6)]
    for i, name in ((1, "rollout1_return-3.5_fail"), (0, "rollout0_return12.25_success")):
        write_video(seed0 / "videos" / f"{name}.mp4", frames, fps=5)  # as video.py names them
        write_png(seed0 / "videos" / f"{name}_strip.png", frame_strip(frames, 4))
    (sweep / "bc" / "failed_job").mkdir(parents=True)
    (sweep / "bc" / "failed_job" / "failed.json").write_text(json.dumps({"error": "algo.lr=-1"}))
    (sweep / "bc" / "running_job").mkdir()
    (sweep / "bc" / "running_job" / "config.yaml").write_text("seed: 5\n")
    return sweep


@pytest.fixture(scope="module")
def made(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("report-out") / "report"
    r = report(f"runs={runs}", f"out={out}")
    assert r.returncode == 0, r.stdout + r.stderr
    return out, r.stdout


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_tables_parse_and_every_cell_counts_its_runs(runs, made):
    out, stdout = made
    rows = read_csv(out / "tables" / "noise_smoke.csv")
    bc = [r for r in rows if r["algorithm"] == "bc"]
    expert = [r for r in rows if r["algorithm"] == "expert"]
    assert len(bc) == 1 and bc[0]["n"] == "2" and bc[0]["variant"] == "run_tag=smoke"
    assert bc[0]["env"] == "zero_noise" and bc[0]["demos"] == "2"
    assert len(expert) == 1 and expert[0]["n"] == "2" and expert[0]["unit"] == "episodes"
    # the cell by hand: z over the pool of both runs' tagged rollouts
    res = [json.loads(p.read_text()) for p in sorted(runs.rglob("results.json"))]
    pool = np.concatenate([r["best"]["returns"] for r in res])
    z = [(r["best"]["return_mean"] - pool.mean()) / pool.std() for r in res]
    assert float(bc[0]["z_mean"]) == pytest.approx(np.mean(z), abs=1e-9)
    assert float(bc[0]["z_se"]) == pytest.approx(np.std(z, ddof=1) / math.sqrt(2), abs=1e-9)
    assert float(bc[0]["pool_rollouts"]) == len(pool)
    assert float(bc[0]["return_mean"]) == pytest.approx(np.mean([r["best"]["return_mean"] for r in res]))
    lo, hi = float(bc[0]["return_ci_lo"]), float(bc[0]["return_ci_hi"])
    assert lo <= float(bc[0]["return_mean"]) <= hi
    md = (out / "tables" / "noise_smoke.md").read_text()
    assert "| BC [run_tag=smoke] | 2 |" in md and "(n=2)" in md and "(n=2 ep.)" in md
    assert "\\begin{tabular}" in (out / "tables" / "noise_smoke.tex").read_text()
    listing = read_csv(out / "tables" / "runs.csv")
    assert sorted(r["status"] for r in listing) == ["failed", "finished", "finished", "unfinished"]
    assert "1 unfinished, 1 failed" in stdout
    w = read_csv(out / "tables" / "wasserstein_smoke.csv")
    assert len(w) == 2 and all(float(r["wasserstein"]) > 0 for r in w)
    assert all(int(r["policy_pairs"]) > 0 and int(r["expert_pairs"]) <= 300 for r in w)


@pytest.mark.slow
def test_figures_exist_and_the_page_references_every_file(made):
    out, _ = made
    for name in FIGURES:
        png, svg = out / "figures" / f"{name}_smoke.png", out / "figures" / f"{name}_smoke.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert "<svg" in svg.read_text()[:2000], name
    page = (out / "index.html").read_text()
    md = (out / "report.md").read_text()
    files = [f for d in ("figures", "tables", "videos") for f in sorted((out / d).rglob("*"))
             if f.is_file()]
    for f in files:
        rel = f.relative_to(out).as_posix()
        assert f"'{rel}'" in page, rel
        assert f"({rel})" in md, rel
    assert "How the numbers are made" in page and "How the numbers are made" in md
    # the held-out panel's numbers: the policy's and the baseline's errors at each evaluation
    rec = read_csv(out / "tables" / "records_smoke.csv")
    keys = {r["key"] for r in rec if r["algorithm"] == "bc"}
    assert {"val/pos_err", "val/rot_err", "val/baseline_pos_err", "val/baseline_rot_err",
            "val/loss", "train/nll"} <= keys
    assert all(r["n"] == "2" for r in rec)  # both seeds


@pytest.mark.slow
def test_policy_video_strips_are_shown_in_rollout_order_beside_their_mp4s(runs, made, tmp_path):
    out, _ = made
    (shown,) = (out / "videos").iterdir()
    assert "bc-zero_noise-demos2-seed0" in shown.name
    names = ["rollout0_return12.25_success", "rollout1_return-3.5_fail"]
    assert sorted(p.name for p in shown.iterdir()) == sorted(
        f"{n}{ext}" for n in names for ext in (".mp4", "_strip.png"))
    source = next(runs.rglob(f"videos/{names[0]}_strip.png"))
    assert (shown / source.name).read_bytes() == source.read_bytes()
    page = (out / "index.html").read_text()
    assert "Policy videos" in page and page.index(names[0]) < page.index(names[1])
    assert "seed 0, budget=smoke: rollout 0, return 12.25, success" in page
    one = tmp_path / "one-video"
    r = report(f"runs={runs}", f"out={one}", "videos.per_run=1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert sorted(p.name for p in next((one / "videos").iterdir()).iterdir()) == [
        f"{names[0]}.mp4", f"{names[0]}_strip.png"]
    r = report(f"runs={runs}", f"out={tmp_path / 'bad'}", "videos.per_run=-1")
    assert r.returncode != 0 and "videos.per_run=-1 must be >= 0" in r.stderr


@pytest.mark.slow
def test_a_second_report_over_the_same_out_is_valid(runs, made):
    out, _ = made
    r = report(f"runs={runs}", f"out={out}")
    assert r.returncode == 0, r.stdout + r.stderr
    assert read_csv(out / "tables" / "noise_smoke.csv")[0]["n"] == "2"
    assert (out / "index.html").exists()
    assert [p.name for p in out.parent.iterdir()] == ["report"]  # no temporary folder left


@pytest.mark.slow
def test_no_runs_is_a_clear_error_and_the_report_is_untouched(made, tmp_path):
    out, _ = made
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    (tmp_path / "empty").mkdir()
    r = report(f"runs={tmp_path / 'empty'}", f"out={out}")
    assert r.returncode != 0 and "no finished runs" in r.stderr
    r = report(f"runs={tmp_path / 'nowhere'}", f"out={out}")
    assert r.returncode != 0 and "is not a folder" in r.stderr
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "data.txt").write_text("keep")
    r = report(f"runs={out.parent}", f"out={tmp_path / 'precious'}")
    assert r.returncode != 0 and "did not write" in r.stderr
    assert (tmp_path / "precious" / "data.txt").read_text() == "keep"


# ------------------------------------------------------------------ hand-computed inputs
def test_pooled_statistics_equal_those_of_all_values(rng):
    groups = [rng.normal(m, s, size=n) for m, s, n in ((0, 1, 10), (5, 2, 3), (-2, 0.5, 7), (1, 0, 1))]
    mean, std, n = metrics.pooled_mean_std(
        (len(g), g.mean(), g.std(ddof=1) if len(g) > 1 else 0.0) for g in groups)
    allv = np.concatenate(groups)
    assert n == len(allv) and mean == pytest.approx(allv.mean()) and std == pytest.approx(allv.std())
    assert metrics.standardise([3.0, 5.0], 4.0, 2.0).tolist() == [-0.5, 0.5]
    assert np.isnan(metrics.standardise([1.0], 1.0, 0.0)).all()  # no spread: undefined
    assert metrics.mean_se([1.0, 3.0]) == (2.0, 1.0, 2)
    m, se, n = metrics.mean_se([4.0])
    assert (m, n) == (4.0, 1) and math.isnan(se)


def test_bootstrap_percentile_cis():
    assert metrics.bootstrap_ci([2.5] * 5, 500, 0) == (2.5, 2.5)  # constant: zero width
    # resampled means of [0, 1] are 0, 0.5, 1 with prob. 1/4, 1/2, 1/4: the 95% CI is [0, 1]
    assert metrics.bootstrap_ci([0.0, 1.0], 4000, 0) == (0.0, 1.0)
    lo, hi = metrics.bootstrap_ci([0.0, 1.0], 4000, 0, level=0.4)  # 30%-70%: the middle mass
    assert lo == hi == 0.5
    assert all(math.isnan(v) for v in metrics.bootstrap_ci([1.0], 100, 0))
    # the seed fixes the resamples: the same seed gives the same interval, another seed another
    assert metrics.bootstrap_ci([1.0, 2.0, 7.0], 300, 3) == metrics.bootstrap_ci([1.0, 2.0, 7.0], 300, 3)
    assert len({metrics.bootstrap_ci([1.0, 2.0, 7.0, 4.0, 9.0], 50, s) for s in range(4)}) > 1


def test_spider_metrics():
    assert metrics.hyperparameter_tolerance([0.5, 1.0, 0.0]) == pytest.approx(50.0)
    assert math.isnan(metrics.hyperparameter_tolerance([]))
    assert metrics.noise_tolerance([0.2, 0.6], [10, 30]) == pytest.approx(50.0)  # (2 + 18) / 40
    assert metrics.performance([1.0, 0.0], [10, 10]) == pytest.approx(50.0)
    assert math.isnan(metrics.performance([], []))
    evals = [dict(step=10, wall_s=1.0, train_wall_s=5.0), dict(step=20, wall_s=2.0, train_wall_s=9.0),
             dict(step=30, wall_s=3.0, train_wall_s=14.0)]
    assert metrics.time_to_selected_policy(evals, 1) == pytest.approx(9.0 + 1.0 + 2.0)
    old = [{k: v for k, v in e.items() if k != "train_wall_s"} for e in evals]
    assert metrics.time_to_selected_policy(old, 1, train_wall_s=30.0) == pytest.approx(20.0 + 3.0)
    eff = metrics.compute_efficiency({"a": 10.0, "b": 100.0, "c": 1000.0, "d": math.nan})
    assert eff["a"] == pytest.approx(100) and eff["b"] == pytest.approx(50) and eff["c"] == pytest.approx(0)
    assert math.isnan(eff["d"])
    assert metrics.compute_efficiency({"only": 42.0}) == {"only": 100.0}
    # two shifts (1 -> -1 twice) in 3 + 3 intervals; 0 is not negative
    assert metrics.training_stability([[1, -1, 1, -1], [-1, 2, 0, 3]]) == pytest.approx(100 * (1 - 2 / 6))
    assert metrics.training_stability([[5.0]]) != metrics.training_stability([[5.0]])  # no interval: NaN


def test_wasserstein_on_known_point_sets():
    assert metrics.wasserstein([[0.0], [1.0]], [[2.0], [3.0]]) == pytest.approx(2.0)
    pts = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert metrics.wasserstein(pts, pts + [3.0, 4.0]) == pytest.approx(5.0)  # not 25: Euclidean
    assert metrics.wasserstein([[0.0]], [[1.0], [3.0]]) == pytest.approx(2.0)  # 0.5*1 + 0.5*3
    expert = np.array([[-1.0], [1.0]])
    # pooled: {-1, 1, 1, 3} has std sqrt(2); raw W1 2 -> 2 / sqrt(2)
    w, n_p, n_e = metrics.standardised_wasserstein(np.array([[1.0], [3.0]]), expert, 100, 0)
    assert (w, n_p, n_e) == (pytest.approx(math.sqrt(2.0)), 2, 2)
    w10, _, _ = metrics.standardised_wasserstein(np.array([[10.0], [30.0]]), 10 * expert, 100, 0)
    assert w10 == pytest.approx(math.sqrt(2.0))  # units do not matter after standardising
    big = np.arange(50.0).reshape(-1, 1)
    assert metrics.standardised_wasserstein(big, big, 10, 0)[1:] == (10, 10)


def test_a_feature_the_expert_keeps_near_constant_cannot_dominate_the_distance():
    """The expert's second feature varies by 1e-6 (a rotation action); the policy's by 0.05
    (its sampling noise). Scaled by the expert's std that feature alone gave W1 ~ 5e4; by the
    pooled std each feature's means lie at most 2 apart, so W1 stays of order one."""
    rng = np.random.default_rng(0)
    expert = np.column_stack([rng.normal(0, 1, 200), 1.0 + rng.normal(0, 1e-6, 200)])
    policy = np.column_stack([rng.normal(0.5, 1, 200), 1.0 + rng.normal(0, 0.05, 200)])
    w, _, _ = metrics.standardised_wasserstein(policy, expert, 200, 0)
    w_obs, _, _ = metrics.standardised_wasserstein(policy, expert, 200, 0, columns=slice(0, 1))
    expert_scaled = metrics.wasserstein(policy / expert.std(0), expert / expert.std(0))
    assert expert_scaled > 1e4  # the old rule
    assert w_obs < w < 2.5  # the near-constant feature adds a bounded amount


def test_chunked_samples_pair_the_newest_observation_with_the_first_executed_action():
    """Replay the logging of run_evaluation around a real ChunkExecutor: the rows chunk_rows
    keeps are exactly the decision steps, and their action is the chunk's first executed."""
    from algorithms.common.chunking import ChunkExecutor

    h, a, p = 2, 3, 5
    calls = []

    def predict(window):  # chunk row j of call c = 100 c + j; window's newest obs recorded
        calls.append(window[:, -1, 0].clone())
        chunk = 100.0 * len(calls) + torch.arange(p, dtype=torch.float32)
        return chunk.expand(window.shape[0], p)[..., None]

    ex = ChunkExecutor(predict, h, a, p)
    ex.reset(3)
    lengths = [5, 8, 2]
    rollout, actions, obs_log, decided = [], [], [], []
    for t in range(max(lengths)):
        n_before = len(calls)
        obs = torch.tensor([[10.0 * t + i] for i in range(3)])
        act = ex(obs)
        for i in range(3):
            if t < lengths[i]:  # only live rollouts are logged
                rollout.append(i)
                actions.append(float(act[i, 0]))
                obs_log.append(float(obs[i, 0]))
                decided.append(len(calls) > n_before)
    rows = chunk_rows(np.array(rollout), a)
    assert rows.tolist() == np.nonzero(decided)[0].tolist()
    for r in rows:
        call = int(actions[r] // 100)
        assert actions[r] == 100 * call + (h - 1)          # the first executed row of the chunk
        assert obs_log[r] == float(calls[call - 1][rollout[r]])  # with the newest observation
    assert chunk_rows(np.array([0, 1, 0]), 1).tolist() == [0, 1, 2]


def test_variants_keep_settings_apart():
    base = ["seed=1", "env=zero_noise", "demos=50", "algo=bc", "experiment=noise_table",
            "data.root=/x", "progress=False", "hydra/launcher=parallel"]
    assert variant_of(base) == ""
    assert variant_of(base + ["algo.lr=1e-4", "+run_tag=a"]) == "algo.lr=1e-4 run_tag=a"
    assert variant_of(base, run_tag="smoke") == "run_tag=smoke"
    design = base + ["experiment=sensitivity", "sensitivity.row=3"]
    assert variant_of(design) == ""
    assert variant_of(design + ["sensitivity.perturbation=0.1"]) == "sensitivity.perturbation=0.1"
    assert variant_of(base + ["algo.lr=1e-4"], kind="trial") == variant_of(base, kind="trial")


def fake_run(root: Path, name: str, *, algo="bc", env="zero_noise", demos=50, seed=0,
             budget="cpu", overrides=(), returns=(1.0, 3.0), success=0.5, curve=(0.0, 2.0),
             study=None, trial=None, sensitivity=None):
    """A results.json as train.py writes it (hand-made numbers, for grouping logic)."""
    d = root / name
    d.mkdir(parents=True)
    evals = [dict(step=10 * (k + 1), return_mean=v, return_se=0.0, success_rate=success,
                  env_steps=10, wall_s=1.0, train_wall_s=2.0 * (k + 1)) for k, v in enumerate(curve)]
    best = dict(evals[-1], return_mean=float(np.mean(returns)), eval_index=len(evals) - 1,
                returns=list(returns), successes=[success > 0] * len(returns))
    (d / "results.json").write_text(json.dumps(dict(
        algorithm=algo, env=env, demos=demos, seed=seed, budget=budget, evaluations=evals,
        best=best, train_wall_s=2.0 * len(curve), rollouts=len(returns), dataset=None,
        overrides=[f"seed={seed}", *overrides], study=study, trial=trial, sensitivity=sensitivity)))
    return d


def test_cells_never_mix_budgets_or_variants_and_dagger_is_replicated(tmp_path):
    fake_run(tmp_path, "a", seed=0)
    fake_run(tmp_path, "b", seed=1, returns=(5.0, 7.0))
    fake_run(tmp_path, "c", seed=0, budget="smoke")
    fake_run(tmp_path, "d", seed=0, overrides=["algo.lr=1e-4"])
    fake_run(tmp_path, "e", seed=0, demos=200)
    fake_run(tmp_path, "f", algo="dagger", demos=200, seed=0, returns=(9.0, 11.0))
    fake_run(tmp_path, "copy/a", seed=0)  # the same run twice: counted once
    scan = find_runs([tmp_path])
    assert len(scan.runs) == 6 and len(scan.duplicates) == 1
    cpu = [r for r in scan.runs if r.budget == "cpu"]
    t = noise_table(cpu, Settings(resamples=50))
    cells = {(s, d): t.cells[(s, d, "zero_noise")] for s, d in t.rows}
    assert cells[(("bc", ""), 50)].n == 2 and cells[(("bc", "algo.lr=1e-4"), 50)].n == 1
    assert cells[(("bc", "algo.lr=1e-4"), 200)].missing  # shown as missing, not filled in
    rep, own = cells[(("dagger", ""), 50)], cells[(("dagger", ""), 200)]
    assert rep.replicated_from == 200 and own.replicated_from is None
    assert rep.n == own.n == 1 and rep.z == own.z
    # the pool: all cpu runs' tagged rollouts, each run once (not the replica, not smoke)
    pool = np.array([1, 3, 5, 7, 1, 3, 1, 3, 9, 11], dtype=float)
    assert t.pool[2] == len(pool) and t.pool[0] == pytest.approx(pool.mean())
    assert t.pool[1] == pytest.approx(pool.std())
    sp = spider_table(cpu)
    assert math.isnan(sp.values[(("bc", ""), "hyperparameter tolerance")][0])  # no trials: a gap
    assert sp.values[(("bc", ""), "performance")] == (pytest.approx(50.0), 3)
    assert math.isnan(sp.values[(("bc", ""), "noise tolerance")][0])


@pytest.mark.slow
def test_sensitivity_rows_and_search_trials_find_their_tables(tmp_path):
    from omegaconf import OmegaConf

    from sweeps.report import report as make_report

    runs = tmp_path / "runs"
    fake_run(runs, "train", demos=200, returns=(0.0, 2.0))
    for row in (0, 2):  # two of the design's four rows, one run each
        fake_run(runs, f"sens{row}", demos=200, overrides=["+sensitivity=bc", f"sensitivity.row={row}"],
                 returns=(10.0 + row, 12.0 + row), success=1.0,
                 sensitivity=dict(row=row, rows=4, design="factorial", levels=[0, 1], values={}))
    for k, rate in enumerate((0.2, 0.6)):
        fake_run(runs, f"trial{k}", demos=200, study="bc_search", trial=k, success=rate,
                 overrides=["hparams_search=bc", f"algo.lr={k + 1}e-4"])
    cfg = OmegaConf.load(ROOT / "conf" / "report" / "config.yaml")
    cfg.runs, cfg.out = str(runs), str(tmp_path / "report")
    cfg.bootstrap.resamples = 100
    out = make_report(cfg)
    sens = [r for r in read_csv(out / "tables" / "sensitivity_cpu.csv") if r["algorithm"] == "bc"]
    assert len(sens) == 1 and sens[0]["n"] == "2" and sens[0]["unit"] == "rows"
    assert sens[0]["variant"] == "" and sens[0]["design_rows_done"] == "2" and sens[0]["design_rows"] == "4"
    pool = np.array([10, 12, 12, 14], dtype=float)  # its own pool: the sensitivity runs only
    z = [(11 - pool.mean()) / pool.std(), (13 - pool.mean()) / pool.std()]
    assert float(sens[0]["z_mean"]) == pytest.approx(np.mean(z))
    assert float(sens[0]["success_mean"]) == 1.0
    assert "2 of 4" in (out / "tables" / "sensitivity_cpu.md").read_text()
    assert "\\begin{tabular}" in (out / "tables" / "sensitivity_cpu.tex").read_text()
    noise = read_csv(out / "tables" / "noise_cpu.csv")
    assert [r["n"] for r in noise if r["algorithm"] == "bc"] == ["1"]  # trials and rows stay out
    assert [r["n"] for r in noise if r["algorithm"] == "expert"] == ["0"]  # no dataset: missing
    spider = {r["metric"]: r for r in read_csv(out / "tables" / "spider_cpu.csv")}
    assert float(spider["hyperparameter tolerance"]["value"]) == pytest.approx(40.0)
    assert spider["hyperparameter tolerance"]["n"] == "2"
    # no run has rollouts to compare: one line saying so and what makes the data, no empty table
    assert not (out / "tables" / "wasserstein_cpu.csv").exists()
    page = (out / "index.html").read_text()
    assert "Wasserstein distance to the expert (zero_noise, 200 demos): left out, no best_rollouts.npz" in page
    assert "Table III" in page and "sensitivity_cpu.tex" in page


def test_naming_a_groups_default_is_no_variant():
    assert variant_of(["scene=reference", "seed=0"]) == ""
    assert variant_of(["scene=realistic", "seed=0"]) == "scene=realistic"


def test_every_evaluation_of_every_run_and_its_mean(tmp_path):
    from sweeps.report_tables import evaluation_grid, evaluation_rows

    fake_run(tmp_path, "a", seed=0, curve=(0.0, 2.0, 1.0), success=0.4)
    fake_run(tmp_path, "b", seed=1, curve=(3.0, 1.0), success=1.0, overrides=["scene=realistic"])
    rows = evaluation_rows(find_runs([tmp_path]).runs)
    assert [(r["seed"], r["variant"]) for r in rows] == [(0, ""), (1, "scene=realistic")]
    assert rows[0]["successes"] == [40.0, 40.0, 40.0] and rows[0]["mean_success"] == 40.0
    assert rows[0]["best_eval"] == 3  # fake_run's best is its last evaluation
    grid = evaluation_grid(rows, "cpu")
    assert grid.header[5:8] == ["eval 1", "eval 2", "eval 3"]
    assert grid.rows[1][5:8] == ["100", "100", ""]  # a shorter run leaves its cells empty


def test_results_at_a_glance_names_budget_variant_and_seeds(tmp_path):
    from sweeps.report_tables import glance_grid, seeds_text

    assert seeds_text([4, 0, 1, 2]) == "0-2, 4" and seeds_text([3]) == "3"
    for seed in (0, 1, 2):
        fake_run(tmp_path, f"bc{seed}", seed=seed, demos=200, success=0.9)
    fake_run(tmp_path, "dz", algo="dagger", demos=200, env="zero_noise")
    fake_run(tmp_path, "dz1", algo="dagger", seed=1, demos=200, env="zero_noise")
    fake_run(tmp_path, "dh", algo="dagger", demos=200, env="high_noise")
    fake_run(tmp_path, "real", seed=0, demos=200, overrides=["scene=realistic"])
    t = noise_table(find_runs([tmp_path]).runs, Settings(resamples=20))
    grid = glance_grid([t], {"bc": {"zero_noise": 0.43}, "dagger": {"zero_noise": 0.42,
                                                                     "high_noise": 0.39}})
    by = {(r[0], r[2]): r for r in grid.rows}
    bc = by[("BC", "-")]
    assert bc[1:4] == ["cpu", "-", "0-2"] and bc[4:6] == ["90 %", "2.0"] and bc[6].endswith("(n=3)")
    assert bc[7:10] == ["not run"] * 3 and bc[10:] == ["0.43", "n/a"]
    assert by[("BC", "scene=realistic")][-2:] == ["-", "-"]  # the paper did not study it
    assert by[("DAgger", "-")][7] == "50 %" and by[("DAgger", "-")][-1] == "0.39"
    assert by[("DAgger", "-")][3] == "zero 0-1; high 0"  # fewer seeds at one level: said


def committed_blocks(page: str) -> dict[str, str]:
    from sweeps.report import generated_blocks

    return generated_blocks((ROOT / page).read_text())


def test_the_readmes_results_table_is_the_reports():
    """The README's table is generated: `python -m sweeps.report runs=results` writes it to
    tables/glance.md, and this is the same table computed from the committed records."""
    from omegaconf import OmegaConf

    from sweeps.report import glance, settings_from

    cfg = OmegaConf.load(ROOT / "conf" / "report" / "config.yaml")
    grid = glance(find_runs([ROOT / "results"]).runs, settings_from(cfg),
                  OmegaConf.to_container(cfg.paper))
    assert committed_blocks("README.md")["tables/glance.md"] == grid.markdown(), (
        "the README's results table is stale: regenerate it with "
        "`python -m sweeps.report runs=results docs=[README.md,docs/results.md]`")


def test_every_evaluation_table_in_the_docs_is_the_reports():
    """docs/results.md's per-run tables (success and learning, per budget) are generated
    blocks too."""
    from sweeps.report_tables import captioned_markdown, evaluation_grid, evaluation_rows, learning_grid

    runs = find_runs([ROOT / "results"]).runs
    grids = {"evaluations": evaluation_grid, "learning": learning_grid}
    blocks = {k: v for page in ("README.md", *(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")))
              for k, v in committed_blocks(page).items()
              if k.removeprefix("tables/").split("_")[0] in grids}
    assert {"tables/evaluations_cpu.md", "tables/evaluations_paper.md",
            "tables/learning_cpu.md"} <= set(blocks)
    for name, text in blocks.items():
        kind, budget = name.removeprefix("tables/").removesuffix(".md").split("_", 1)
        rows = evaluation_rows([r for r in runs if r.budget == budget])
        assert text == captioned_markdown(grids[kind](rows, budget)), (
            f"the {name} block in the docs is stale: regenerate it with "
            f"`python -m sweeps.report runs=results docs=[README.md,docs/results.md]`")


def test_docs_blocks_are_refilled_from_the_report_and_a_bad_one_changes_nothing(tmp_path):
    from omegaconf import OmegaConf

    from sweeps.report import report as make_report
    from sweeps.runs import RunsError

    runs = tmp_path / "runs"
    fake_run(runs, "a", demos=200, curve=(0.0, 2.0), success=1.0)
    fake_run(runs, "b", demos=200, seed=1, curve=(1.0, 3.0), success=0.5)
    block = "<!-- generated by sweeps.report: tables/{} -->\nstale\n<!-- end of the generated table -->"
    doc = tmp_path / "page.md"
    doc.write_text(f"# Page\n\n{block.format('glance.md')}\n\ntext\n\n{block.format('evaluations_cpu.md')}\n")
    cfg = OmegaConf.load(ROOT / "conf" / "report" / "config.yaml")
    cfg.runs, cfg.out, cfg.docs = str(runs), str(tmp_path / "report"), [str(doc)]
    cfg.bootstrap.resamples = 50
    out = make_report(cfg)
    text = doc.read_text()
    assert "stale" not in text and text.startswith("# Page\n\n") and "\n\ntext\n\n" in text
    assert (out / "tables" / "glance.md").read_text() in text
    assert (out / "tables" / "evaluations_cpu.md").read_text() in text
    assert "| BC | - | zero_noise | 200 | 1 | 50 | 50 | 50 | 50 (eval 2) | 2.00 | 0.1 |" in text

    # a block naming a table this report does not write: an error, and no file changes
    other = tmp_path / "other.md"
    other.write_text(block.format("evaluations_paper.md") + "\n")
    doc.write_text(block.format("glance.md") + "\n")
    before = doc.read_text(), other.read_text()
    cfg.docs = [str(doc), str(other)]
    with pytest.raises(RunsError, match="evaluations_paper.md"):
        make_report(cfg)
    assert (doc.read_text(), other.read_text()) == before
    # a begin line without its end line: said, and the prose after it is never taken for table
    doc.write_text("<!-- generated by sweeps.report: tables/glance.md -->\nprose\n\n"
                   + block.format("evaluations_cpu.md") + "\n")
    before = doc.read_text()
    cfg.docs = [str(doc)]
    with pytest.raises(RunsError, match="not closed"):
        make_report(cfg)
    assert doc.read_text() == before
    # a file without a block: said before any report is built
    cfg.docs, cfg.out = [str(tmp_path / "runs" / "a" / "results.json")], str(tmp_path / "never")
    with pytest.raises(RunsError, match="generated block"):
        make_report(cfg)
    assert not (tmp_path / "never").exists()


def test_a_figure_without_data_is_one_line_naming_what_makes_it(tmp_path):
    """Records carry results, not logs or videos: the report says so instead of drawing an
    empty figure."""
    from omegaconf import OmegaConf

    from sweeps.report import build_report

    fake_run(tmp_path / "runs", "a", seed=0)
    cfg = OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "report" / "config.yaml")
    cfg.runs, cfg.out = str(tmp_path / "runs"), str(tmp_path / "out")
    cfg.bootstrap.resamples = 20
    cfg.figures.formats = ["png"]
    echo = build_report(cfg, tmp_path / "out")
    page = (tmp_path / "out" / "report.md").read_text()
    assert any(e.startswith("Training loss: left out") for e in echo)
    assert "python video.py run=<run dir>" in page
    assert not list((tmp_path / "out" / "figures").glob("training_loss_*"))


def test_each_algorithm_is_drawn_in_its_own_colour_and_marker():
    """Curves that coincide (two algorithms at 0 % throughout) stay apart by their markers."""
    from sweeps.report_figures import MARKERS, colour, marker

    algos = ("bc", "ibc", "dagger", "gail", "act", "diffusion")
    assert len({marker(a) for a in algos}) == len({colour(a) for a in algos}) == len(algos)
    assert marker("my_algo") in set(MARKERS) - {marker(a) for a in algos}  # a new one: its own


def test_held_out_curves_keep_noise_levels_apart(tmp_path):
    """Each noise level has its own data and mean-action baseline: averaging them would mix
    two different quantities (and a zero-noise gap of -2 with a high-noise one of +0.6)."""
    import json as _json

    from sweeps.report_figures import diagnostics_chart, heldout_chart
    from sweeps.report_tables import record_curves

    for name, env, seed, err in (("z0", "zero_noise", 0, 1.0), ("z1", "zero_noise", 1, 3.0),
                                 ("h0", "high_noise", 0, 10.0)):
        d = fake_run(tmp_path / "runs", name, env=env, seed=seed, demos=200)
        res = _json.loads((d / "results.json").read_text())
        for e in res["evaluations"]:
            e["validation"] = {"val/pos_err": err, "val/baseline_pos_err": 2 * err,
                               "val/rot_err": err, "val/baseline_rot_err": 2 * err, "val/loss": -err}
        (d / "results.json").write_text(_json.dumps(res))
    curves = record_curves(find_runs([tmp_path / "runs"]).runs)
    cells = curves[("bc", "")]
    assert list(cells) == [("zero_noise", 200), ("high_noise", 200)]
    x, y, n = cells[("zero_noise", 200)]["val/pos_err"]
    assert n == 2 and list(y) == [2.0, 2.0] and list(x) == [0.5, 1.0]
    assert list(cells[("high_noise", 200)]["val/baseline_pos_err"][1]) == [20.0, 20.0]
    assert heldout_chart(curves, "cpu", tmp_path / "ho", ["png"])[0].stat().st_size > 0
    assert list(cells[("high_noise", 200)]["val/loss"][1]) == [-10.0, -10.0]
    assert diagnostics_chart(curves, "cpu", tmp_path / "dg", ["png"])[0].stat().st_size > 0
