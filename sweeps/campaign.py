"""A campaign: a long list of train.py runs that outlives any one session.

    python -m sweeps.campaign plan evidence_cpu           # every run's state, CPU-hours left
    python -m sweeps.campaign run evidence_cpu --jobs 2   # keep 2 cores busy until all are done
    python -m sweeps.campaign save evidence_cpu           # carry unfinished runs' checkpoints

A campaign is a file `conf/campaign/<name>.yaml`: the experiment every run gets, groups of
runs (each a product of algorithms, noise levels and seeds, in priority order; a group may add
`overrides`, which make its runs a variant in their own run directories, and its own prior
`estimate_h`), the cores a run keeps busy and a prior estimate of each algorithm's wall time.
Every run is an ordinary `train.py` run directory, so relaunching continues the campaign: a
finished run is kept, an unfinished one resumes from its `checkpoint.pt` (train.py does both),
the rest start. A run another process works in (train.py holds its folder: a runner still
going, a shell) is shown `running` and left to it; once it is let go, its record is kept or,
unfinished, it resumes here.

Sessions end and machines change, so two things are copied out of `outputs/` as they happen:
each finished run's record (`sweeps.records`: results, config, best rollouts and the policy
when small) into the campaign's `records` folder, and, every `save_every_min` and at `save`,
the checkpoint of every unfinished run into its `checkpoints` folder. `run` puts a carried
checkpoint back before it resumes a run that is missing from `outputs/`. Commit both folders.

The plan's estimate of what is left comes from measured times (and each run's expected end,
`ends in h`, from running them in plan order on the cores given): a finished run's training and
evaluation wall time, an unfinished run's time per evaluation so far; a run not started takes
the mean of its algorithm's measured runs at the same noise level (else at any level, else
the campaign's prior), times the cores it keeps busy.
"""
from __future__ import annotations

import itertools
import json
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from algorithms.common.run_settings import run_folder_busy

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGNS = ROOT / "conf" / "campaign"


class CampaignError(ValueError):
    """A campaign that cannot be planned (no such file, a bad entry)."""


@dataclass
class Job:
    algo: str
    env: str
    seed: int
    overrides: list[str]
    variant: tuple[str, ...] = ()  # the group's own overrides beyond algo, env and seed
    prior_h: float | None = None   # the group's prior wall hours per run, if it gives one
    run_dir: Path = Path()
    state: str = "not started"  # done | partial | failed | not started
    evals_done: int = 0
    evals_total: int = 0
    wall_s: float = 0.0  # measured so far (training + evaluations)
    left_s: float = 0.0  # estimated wall time still needed
    cores: int = 1
    detail: str = ""
    busy: bool = False  # a train.py (another campaign runner, a shell) works in it now

    @property
    def key(self) -> str:
        return "/".join([self.algo, self.env, f"seed{self.seed}", *self.variant])


@dataclass
class Campaign:
    name: str
    experiment: str
    records: Path
    checkpoints: Path
    runs_root: Path
    groups: list[dict]
    cores: dict[str, int] = field(default_factory=dict)
    estimate_h: dict[str, float] = field(default_factory=dict)
    save_every_min: float = 15.0
    carry_max_mb: float = 50.0

    def jobs(self) -> list[Job]:
        out, seen = [], set()
        for g in self.groups:
            variant = tuple(str(o) for o in g.get("overrides", ()))
            for algo, env, seed in itertools.product(g["algo"], g["env"], g["seed"]):
                if (algo, env, seed, variant) in seen:
                    continue
                seen.add((algo, env, seed, variant))
                out.append(Job(algo, env, int(seed), [f"experiment={self.experiment}",
                                                       f"algo={algo}", f"env={env}",
                                                       f"seed={seed}", *variant],
                               variant=variant, prior_h=g.get("estimate_h"),
                               cores=int(self.cores.get(algo, 1))))
        return out


def load_campaign(name: str) -> Campaign:
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", name) or ".." in name:
        raise CampaignError(f"campaign {name!r} is not a campaign name: give the name of a file "
                            f"in conf/campaign/ without .yaml (no '/' or '..')")
    path = CAMPAIGNS / f"{name}.yaml"
    if not path.exists():
        known = ", ".join(sorted(p.stem for p in CAMPAIGNS.glob("*.yaml"))) or "none"
        raise CampaignError(f"no campaign {name!r} (conf/campaign/{name}.yaml); known: {known}")
    spec = yaml.safe_load(path.read_text()) or {}
    need = ("experiment", "records", "checkpoints", "groups")
    missing = [k for k in need if k not in spec]
    if missing:
        raise CampaignError(f"{path} lacks {', '.join(missing)}")
    for i, g in enumerate(spec["groups"]):
        if (not isinstance(g, dict) or not {"algo", "env", "seed"} <= set(g)
                or not set(g) <= {"algo", "env", "seed", "overrides", "estimate_h"}):
            raise CampaignError(f"{path}: group {i} must give algo, env and seed lists "
                                f"(and may give overrides and estimate_h), got {g}")
        if not isinstance(g.get("overrides", []), list) or any(
                not isinstance(o, str) or "=" not in o for o in g.get("overrides", [])):
            raise CampaignError(f"{path}: group {i}'s overrides must be a list of key=value "
                                f"strings, got {g['overrides']!r}")
        if "estimate_h" in g and not (isinstance(g["estimate_h"], (int, float))
                                      and g["estimate_h"] > 0):
            raise CampaignError(f"{path}: group {i}'s estimate_h must be a number of hours > 0, "
                                f"got {g['estimate_h']!r}")
    rel = lambda p: Path(p) if Path(p).is_absolute() else ROOT / p  # noqa: E731
    folders = {k: rel(spec[k]).resolve() for k in ("records", "checkpoints")}
    folders["runs_root"] = rel(spec.get("runs_root", "outputs/runs")).resolve()
    for a, b in (("records", "checkpoints"), ("records", "runs_root"), ("checkpoints", "runs_root")):
        x, y = folders[a], folders[b]
        if x == y or x in y.parents or y in x.parents:
            raise CampaignError(f"{path}: {a} ({spec.get(a, 'outputs/runs')}) and {b} "
                                f"({spec.get(b, 'outputs/runs')}) overlap; each needs a folder of "
                                f"its own (saving would replace one with the other)")
    return Campaign(name=name, experiment=str(spec["experiment"]), records=rel(spec["records"]),
                    checkpoints=rel(spec["checkpoints"]),
                    runs_root=rel(spec.get("runs_root", "outputs/runs")),
                    groups=spec["groups"], cores=dict(spec.get("cores") or {}),
                    estimate_h={k: float(v) for k, v in (spec.get("estimate_h") or {}).items()},
                    save_every_min=float(spec.get("save_every_min", 15.0)),
                    carry_max_mb=float(spec.get("carry_max_mb", 50.0)))


def resolve_run_dirs(c: Campaign, jobs: list[Job]) -> None:
    """Each job's run directory, as train.py names it (its config composed, not run)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from bimanual import cli
    from bimanual.config import CONF_DIR

    cli.register_resolvers()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        for j in jobs:
            try:
                cfg = compose(config_name="config", overrides=j.overrides, return_hydra_config=True)
            except Exception as err:  # noqa: BLE001 - Hydra's errors name the bad override
                raise CampaignError(f"{c.name}: {' '.join(j.overrides)} does not compose: {err}")
            HydraConfig.instance().set_config(cfg)
            rel = Path(str(OmegaConf.select(cfg, "hydra.run.dir")))
            if rel.parts[:2] != ("outputs", "runs"):
                raise CampaignError(f"{c.name}: {' '.join(j.overrides)} names its own run "
                                    f"directory ({rel}); a campaign places runs itself")
            j.run_dir = c.runs_root.joinpath(*rel.parts[2:])
            j.evals_total = int(cfg.eval.num_evals)


def _relative(c: Campaign, j: Job) -> Path:
    return j.run_dir.relative_to(c.runs_root)


def made_pinned(results: dict) -> bool:
    """A record counts as the benchmark's only when every session that trained it ran with
    pinned CPU numerics (records from before the pin are remade)."""
    code = results.get("code") or []
    return bool(code) and all((v.get("numerics") or {}).get("pinned") for v in code)


def measure(c: Campaign, jobs: list[Job]) -> None:
    """Each job's state and measured wall time, from its run directory (or, missing there,
    from a carried checkpoint)."""
    for j in jobs:
        j.busy = run_folder_busy(j.run_dir)
        try:
            _measure_one(c, j)
        except (OSError, ValueError, KeyError, TypeError) as err:  # CheckpointError too
            # one bad file costs its run, not the plan: named, and the others go on
            j.state, j.detail = "failed", f"unreadable: {' '.join(str(err).split())[:200]}"


def _measure_one(c: Campaign, j: Job) -> None:
    """One job's state from its files (their errors go to the caller)."""
    from algorithms.common import checkpoint

    res = j.run_dir / "results.json"
    if res.exists():
        r = _read_json(res)
        j.state, j.evals_done = "done", len(r["evaluations"])
        j.wall_s = float(r["train_wall_s"]) + sum(float(e["wall_s"]) for e in r["evaluations"])
        return
    record = c.records / _relative(c, j) / "results.json"
    r = _read_json(record) if record.exists() else None
    if r is not None and made_pinned(r):  # finished on another machine; record committed
        j.state, j.evals_done = "done", len(r["evaluations"])
        j.wall_s = float(r["train_wall_s"]) + sum(float(e["wall_s"]) for e in r["evaluations"])
        j.detail = "record only"
        return
    if r is not None:  # kept until the run made again replaces it
        j.detail = "record predates pinned numerics: remade"
    ckpt = j.run_dir / "checkpoint.pt"
    if not ckpt.exists():
        ckpt = c.checkpoints / _relative(c, j) / "checkpoint.pt"
        if ckpt.exists():
            j.detail = "carried checkpoint"
    if ckpt.exists():
        state = checkpoint.load(ckpt)
        evs = state["evaluations"]
        j.state, j.evals_done = "partial", len(evs)
        j.wall_s = float(state["train_wall_s"]) + sum(float(e["wall_s"]) for e in evs)
    elif (j.run_dir / "failed.json").exists():
        j.state = "failed"
        j.detail = _read_json(j.run_dir / "failed.json").get("error", "")


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except ValueError as err:
        raise ValueError(f"{path} ({err})") from None


def estimate(c: Campaign, jobs: list[Job]) -> None:
    """Wall time still needed per job, from the measured runs (see the module's text)."""
    done = [j for j in jobs if j.state == "done" and j.wall_s > 0]
    partial = [j for j in jobs if j.state == "partial" and j.evals_done > 0]

    def whole(j: Job) -> float:
        return j.wall_s if j.state == "done" else j.wall_s / j.evals_done * j.evals_total

    def typical(j: Job) -> float:  # a variant is measured only by runs of the same variant
        same = lambda o: o.algo == j.algo and o.variant == j.variant  # noqa: E731
        for pick in (lambda o: same(o) and o.env == j.env, same):
            seen = [whole(o) for o in done + partial if pick(o)]
            if seen:
                return sum(seen) / len(seen)
        return 3600.0 * (j.prior_h or c.estimate_h.get(j.algo, 1.0))

    for j in jobs:
        if j.state == "done":
            j.left_s = 0.0
        elif j.state == "partial" and j.evals_done > 0:
            j.left_s = j.wall_s / j.evals_done * (j.evals_total - j.evals_done)
        else:
            j.left_s = typical(j)


def plan(c: Campaign) -> list[Job]:
    jobs = c.jobs()
    resolve_run_dirs(c, jobs)
    measure(c, jobs)
    estimate(c, jobs)
    return jobs


def schedule(jobs: list[Job], slots: int) -> dict[str, float]:
    """Each unfinished run's expected end, in seconds from now, if `run` with `slots` cores
    went on from here (the same `next_start` rule; a running run ends after its `left_s`;
    a failed one is tried again, as `run` does; with no run going, the first one starts)."""
    running = [(j, j.left_s) for j in jobs if j.busy]
    todo = [j for j in jobs if j.state != "done" and not j.busy]
    ends, now = {j.key: end for j, end in running}, 0.0
    while todo:
        i = next_start(todo, running, slots, now)
        if i is not None:
            j = todo.pop(i)
            ends[j.key] = now + j.left_s
            running.append((j, ends[j.key]))
            continue
        first = min(running, key=lambda r: r[1])
        running.remove(first)
        now = max(now, first[1])
    return ends


def plan_text(c: Campaign, jobs: list[Job], slots: int) -> str:
    w = max([28, *(len(j.key) for j in jobs)])
    ends = schedule(jobs, slots)
    states = {j.key: "running" if j.busy else (
        j.state + (f" ({j.detail})" if j.detail and j.state != "failed" else "")) for j in jobs}
    sw = max([12, *(len(v) for v in states.values())])
    lines = [f"campaign {c.name}: experiment={c.experiment}, {len(jobs)} runs",
             f"{'run':<{w}} {'state':<{sw}} {'evals':>6} {'wall h':>7} {'left h':>7} {'ends in h':>9} "
             f"cores  run dir"]
    for j in jobs:
        end = f"{ends[j.key] / 3600:>9.2f}" if j.key in ends else f"{'-':>9}"
        lines.append(f"{j.key:<{w}} {states[j.key]:<{sw}} {j.evals_done:>3}/{j.evals_total:<2} "
                     f"{j.wall_s / 3600:>7.2f} {j.left_s / 3600:>7.2f} {end} {j.cores:>5}  "
                     f"{j.run_dir.relative_to(ROOT) if j.run_dir.is_relative_to(ROOT) else j.run_dir}")
        if j.state == "failed":
            lines.append(f"{'':<{w}} failed: {j.detail}")
    counts = {s: sum(j.state == s and not j.busy for j in jobs)
              for s in ("done", "partial", "failed", "not started")}
    counts["running"] = sum(j.busy for j in jobs)
    cpu_h = sum(j.left_s * j.cores for j in jobs) / 3600
    last = max(ends.values(), default=0.0) / 3600
    lines.append(", ".join(f"{n} {s}" for s, n in counts.items() if n)
                 + f"; about {cpu_h:.1f} CPU-hours left; on {slots} cores the last run ends in "
                   f"about {last:.1f} h")
    return "\n".join(lines)


# ------------------------------------------------------------------------------- running
# what a carried checkpoint takes along: enough to resume, and the best policy so far
CARRIED = ("checkpoint.pt", "config.yaml", "starts.json", "policy", "best.pt", "best_rollouts.npz")
def carry_out(c: Campaign, jobs: list[Job]) -> list[Path]:
    """Copy each unfinished run's checkpoint and config (under `carry_max_mb`) into the
    campaign's checkpoints folder; a finished run's carried checkpoint is removed."""
    from bimanual.files import atomic_dir, atomic_write

    copied = []
    for j in jobs:
        dest = c.checkpoints / _relative(c, j)
        if (j.run_dir / "results.json").exists():  # finished: its carry goes, nothing else
            drop_carry(dest)
            continue
        ckpt = j.run_dir / "checkpoint.pt"
        if not ckpt.exists() or ckpt.stat().st_size > c.carry_max_mb * 2 ** 20:
            continue
        dest.mkdir(parents=True, exist_ok=True)
        for name in CARRIED:
            src = j.run_dir / name
            if src.is_dir():  # the policy folder: its files, replaced as a whole
                if not all((dest / name / f.name).is_file() and
                           (dest / name / f.name).read_bytes() == f.read_bytes() for f in src.iterdir()):
                    with atomic_dir(dest / name, replace=True) as tmp:
                        for f in src.iterdir():
                            shutil.copyfile(f, tmp / f.name)
            elif src.exists() and (not (dest / name).exists()
                                   or (dest / name).read_bytes() != src.read_bytes()):
                with atomic_write(dest / name) as tmp:
                    shutil.copyfile(src, tmp)
            elif not src.exists() and (dest / name).is_file():  # the carry mirrors the run
                (dest / name).unlink()
        copied.append(dest)
    return copied


def drop_carry(dest: Path) -> None:
    """Remove what `carry_out` put in `dest` (the CARRIED names), then `dest` if empty."""
    for name in CARRIED:
        p = dest / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif p.is_file():
            p.unlink()
    try:
        dest.rmdir()
    except OSError:
        pass


def carry_in(c: Campaign, j: Job) -> bool:
    """Put a carried checkpoint back where train.py resumes it (only into an empty place)."""
    src = c.checkpoints / _relative(c, j)
    if (j.run_dir / "checkpoint.pt").exists() or not (src / "checkpoint.pt").exists():
        return False
    j.run_dir.mkdir(parents=True, exist_ok=True)
    for name in CARRIED:
        if (src / name).is_dir():
            shutil.copytree(src / name, j.run_dir / name, dirs_exist_ok=True)
        elif (src / name).is_file():
            shutil.copyfile(src / name, j.run_dir / name)
    return True


def keep_record(c: Campaign, j: Job) -> bool:
    from sweeps.records import copy_record

    return copy_record(j.run_dir, c.records / _relative(c, j))


def next_start(todo: list[Job], running: list[tuple[Job, float]], slots: int,
               now: float) -> int | None:
    """Index in `todo` of the run to start now, or None. The first run in plan order when its
    cores are free; else a later one that fits the free cores and is expected to end before
    enough cores free up for the first (`running`: each run with its expected end), so a core
    is not left idle while a two-core run waits and the waiting run is not delayed."""
    if not todo:
        return None
    need = lambda j: min(j.cores, slots)  # noqa: E731
    free = slots - sum(need(j) for j, _ in running)
    if need(todo[0]) <= free:
        return 0
    shadow, freed = float("inf"), free  # when the first run's cores will be free
    for j, end in sorted(running, key=lambda r: r[1]):
        freed += need(j)
        if freed >= need(todo[0]):
            shadow = end
            break
    for i, j in enumerate(todo[1:], 1):
        if need(j) <= free and now + j.left_s <= shadow:
            return i
    return None


def train_command(j: Job) -> list[str]:
    """train.py's command line for a job (a variant's run directory holds '=': quoted)."""
    from bimanual import cli
    return [sys.executable, str(ROOT / "train.py"), *j.overrides, "progress=false",
            cli.quote_value(f"hydra.run.dir={j.run_dir}")]


def run(c: Campaign, slots: int, say=print) -> int:
    """Start or resume every unfinished run, `slots` cores at a time, in plan order (a later
    run fills cores a waiting multi-core run cannot use yet: `next_start`); returns the
    number of runs that failed in this call (they are not retried until the next one)."""
    jobs = plan(c)
    for j in jobs:
        if j.state == "done" and (j.run_dir / "results.json").exists():
            keep_record(c, j)  # a run that finished while nobody was copying
    order = {j.key: i for i, j in enumerate(jobs)}
    todo = [j for j in jobs if j.state != "done" and not j.busy]
    elsewhere = [j for j in jobs if j.busy]  # left to the process that holds them
    say(plan_text(c, jobs, slots))
    logs = c.runs_root.parent / "campaigns" / c.name
    logs.mkdir(parents=True, exist_ok=True)
    running: list[tuple[Job, subprocess.Popen, object]] = []
    ends = {j.key: time.monotonic() + j.left_s for j in elsewhere}  # expected ends (monotonic s)
    failed, last_save = 0, time.monotonic()
    while todo or running or elsewhere:
        for j in [j for j in elsewhere if not run_folder_busy(j.run_dir)]:
            elsewhere.remove(j)  # its holder ended: keep its record, or resume it here
            if (j.run_dir / "results.json").exists():
                keep_record(c, j)
                say(f"{time.strftime('%H:%M:%S')} done elsewhere {j.key}: record kept")
            else:
                todo = sorted([*todo, j], key=lambda t: order[t.key])
        busy = [(j, ends[j.key]) for j, _, _ in running] + [(j, ends[j.key]) for j in elsewhere]
        while (i := next_start(todo, busy, slots, time.monotonic())) is not None:
            j = todo.pop(i)
            ends[j.key] = time.monotonic() + j.left_s
            if carry_in(c, j):
                say(f"{j.key}: resuming from the carried checkpoint")
            log = open(logs / f"{j.key.replace('/', '_')}.log", "a")
            running.append((j, subprocess.Popen(train_command(j), cwd=ROOT, stdout=log, stderr=subprocess.STDOUT), log))
            busy.append((j, ends[j.key]))
            say(f"{time.strftime('%H:%M:%S')} start {j.key} ({j.state}, {j.evals_done}/{j.evals_total})")
        time.sleep(5)
        for item in list(running):
            j, proc, log = item
            if proc.poll() is None:
                continue
            running.remove(item)
            log.close()
            if (j.run_dir / "results.json").exists():
                keep_record(c, j)
                carry_out(c, [j])  # drops its carried checkpoint
                say(f"{time.strftime('%H:%M:%S')} done {j.key}: record in "
                    f"{c.records / _relative(c, j)}")
            else:
                failed += 1
                say(f"{time.strftime('%H:%M:%S')} FAILED {j.key} (exit {proc.returncode}); "
                    f"its log: {logs / (j.key.replace('/', '_') + '.log')}")
        if time.monotonic() - last_save > 60 * c.save_every_min:
            carry_out(c, [j for j, _, _ in running])
            last_save = time.monotonic()
    say(plan_text(c, plan(c), slots))
    return failed


def main(argv=None) -> None:
    from bimanual import cli  # lazy: importing bimanual loads torch

    p = cli.ArgParser(description=__doc__.split("\n\n")[0])
    p.add_argument("command", choices=("plan", "run", "save"),
                   help="plan: print every run's state; run: start/resume them; save: carry checkpoints")
    p.add_argument("campaign", help="a file of conf/campaign/ (e.g. evidence_cpu)")
    p.add_argument("--jobs", type=int, default=2, help="cores to keep busy (default 2)")
    args = p.parse_args(argv)
    if args.jobs < 1:
        cli.fail(f"--jobs={args.jobs} must be >= 1")
    try:
        c = load_campaign(args.campaign)
        if args.command == "plan":
            print(plan_text(c, plan(c), args.jobs))
        elif args.command == "save":
            for d in carry_out(c, plan(c)):
                print(f"carried: {d}")
        else:
            sys.exit(1 if run(c, args.jobs, say=lambda s: print(s, flush=True)) else 0)
    except CampaignError as err:
        cli.fail(str(err))


if __name__ == "__main__":
    main()
