"""Train and evaluate one imitation learning algorithm on the bimanual insertion task.

    python train.py experiment=smoke                  # any algorithm end to end in a minute
    python train.py                                   # BC, zero noise, 200 demos, paper budget
    python train.py algo=dagger env=high_noise demos=50 seed=3
    python train.py algo=act budget=cpu               # a reduced budget that fits 2 cores
    python train.py -m algo=bc,dagger env=zero_noise,high_noise seed=0,1   # a sweep
    python train.py -m hparams_search=bc              # an Optuna study over the paper's grid

The schedule is the paper's: `eval.num_evals` evenly spaced evaluations of `eval.rollouts`
rollouts (one batched env, one policy call per step), the best evaluation by mean return is
kept. Evaluation k draws its starts and noise from the run's `EVALUATION` stream k and the
policy's sampling from `POLICY_SAMPLING` k (`bimanual.seeding`), so nothing a training
collection sees can repeat them. The run directory holds the resolved config, CSV/wandb logs,
`checkpoint.pt` (after every evaluation), `best_rollouts.npz` and, when finished,
`results.json`. Started again with the same command, an unfinished run resumes from its
checkpoint; a finished one is never overwritten. The Hydra main returns the best mean return
(the Optuna objective). In a multirun a failing job is recorded in its run directory
(`failed.json`, with its overrides) and the other jobs still run.
"""
from __future__ import annotations

import bimanual  # noqa: F401  (first: pins the CPU numerics before numpy and torch load)

import json
import logging
import multiprocessing as mp
import subprocess
import sys
import time
from pathlib import Path

# light imports only: `--help` and an impossible setting answer before torch, TorchRL or
# MuJoCo load (they load in `run`, once the settings are known to work)
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from algorithms.common.run_settings import (ConfigError, RunBusy, check_config, check_resumable,
                                            run_folder_lock)
from algorithms.config import learns_from_demos
from bimanual import cli, cpu_numerics
from bimanual.config import CONF_DIR, validate_env_config
from sweeps import sensitivity

cli.register_resolvers()


def spawnable_start_method() -> None:
    """A joblib (loky) worker, where `hydra/launcher=parallel` runs jobs, reports `loky` as the
    start method, which the processes a run spawns (dataset workers, collectors) cannot set:
    they die at start and the run hangs. Those processes are spawned instead."""
    if mp.get_start_method(allow_none=True) not in (None, *mp.get_all_start_methods()):
        mp.set_start_method("spawn", force=True)


def protocol_demos(algo: str, counts: str) -> str:
    """The demo counts a protocol sweeps for `algo`: all of `counts`, or only the largest for
    an algorithm taught by an oracle (its runs are replicated across counts at analysis)."""
    if learns_from_demos(algo):
        return counts
    return str(max(int(c) for c in str(counts).split(",")))


OmegaConf.register_new_resolver("protocol_demos", protocol_demos, replace=True)
log = logging.getLogger("train")


# ----------------------------------------------------------------------------------- run
def run(cfg: DictConfig) -> float:
    from bimanual.files import sweep_temporaries

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    if (run_dir / run_folder_lock.LOCK_NAME).exists():
        MADE_HERE.discard(run_folder_lock.LOCK_NAME)  # not this job's to remove
    with run_folder_lock(run_dir):
        # what a killed train.py of this folder left half-written (only its own train.py
        # writes here, and this one holds the lock)
        sweep_temporaries(run_dir, "*")
        return train_and_evaluate(cfg)


def train_and_evaluate(cfg: DictConfig) -> float:
    # the heavy libraries, now that the settings are known to work
    import functools

    import numpy as np
    import torch

    from algorithms.common import base, checkpoint, policy_file
    from algorithms.common.evaluation import (TRUTH_KEYS, action_change, describe,
                                              evaluation_steps, other_mode_record,
                                              scheduled_evaluation)
    from algorithms.common.loggers import Loggers, cut_csv_logs, hparam_record
    from algorithms.common.numerics import configure, device_record, resolve_device
    from algorithms.common.progress import RunProgress
    from algorithms.common.run_data import (STARTS_FILE, demo_tag, load_expert_data, load_heldout,
                                            start_demos)
    from bimanual.starts import starts_record
    from algorithms.common.validation import validate
    from bimanual import make_env, provenance, seeding
    from bimanual.files import atomic_write, write_json_atomic, write_text_atomic
    from bimanual.seeding import Purpose

    spawnable_start_method()
    perturbation = sensitivity.apply_row(cfg)  # a sensitivity design row, before anything reads algo
    algo_cfg = check_config(cfg)
    hydra_cfg = HydraConfig.get()
    budget = hydra_cfg.runtime.choices.get("budget")
    run_dir = Path(hydra_cfg.runtime.output_dir)
    if (run_dir / "results.json").exists():
        if hydra_cfg.mode == RunMode.MULTIRUN:  # a sweep run again: finished runs are kept
            check_resumable(run_dir, cfg)
            done = json.loads((run_dir / "results.json").read_text())
            log.info("%s is finished: kept as it is (best return %.2f)", run_dir,
                     done["best"]["return_mean"])
            return float(done["best"]["return_mean"])
        raise ConfigError(f"{run_dir} holds a finished run (results.json); it is never "
                          f"overwritten: pass run_tag=<label> for a new run or delete the folder")
    ckpt_path = run_dir / "checkpoint.pt"
    check_run_folder_is_ours(run_dir)
    if (run_dir / "config.yaml").exists():  # a run's folder: continued by its own settings only
        check_resumable(run_dir, cfg)
    device = resolve_device(str(cfg.device))
    if device.type == "cpu":
        torch.set_num_threads(int(cfg.threads))
    numerics = configure(device, str(cfg.precision))
    cpu_numerics.warn_if_unpinned("this run")  # the record says so too (code.numerics)
    computed_on = device_record(device)
    seed = int(cfg.seed)
    np.random.seed(seeding.torch_seed(seed, Purpose.NETWORK_INIT) % 2**32)
    env_cfg = validate_env_config(cfg.env)
    dataset = load_expert_data(cfg, env_cfg)
    train_demos = start_demos(cfg, env_cfg, dataset, "train")
    eval_demos = start_demos(cfg, env_cfg, dataset, cfg.eval.starts)
    heldout = load_heldout(cfg, env_cfg, dataset)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    # which original demos the evaluations start from: a re-evaluation needs no data
    write_json_atomic(run_dir / STARTS_FILE, starts_record(
        eval_demos, str(cfg.eval.starts), demo_tag(env_cfg, dataset, str(cfg.eval.starts))))
    name = f"{cfg.algo.name}-{env_cfg.name}-demos{cfg.demos}-seed{seed}"
    logger = Loggers(cfg, run_dir, name)
    last_training: dict = {}  # the algorithm's latest logged metrics, kept with each evaluation
    # every collection's true outcome (GAIL, DAgger): {"step": [...], key: [...]} (TRUTH_KEYS)
    collection: dict = {"step": [], **{key: [] for key in TRUTH_KEYS}}

    def log_training(metrics: dict, step: int) -> None:
        last_training.update({k: float(v) for k, v in metrics.items()})
        if TRUTH_KEYS[0] in metrics:
            collection["step"].append(int(step))
            for key in TRUTH_KEYS:
                collection[key].append(float(metrics[key]))
        logger(metrics, step)

    def env_factory(num_envs: int, expert_labels: bool = False):
        return functools.partial(make_env, env_cfg, num_envs=num_envs,
                                 horizon=int(cfg.eval.train_horizon), demos=train_demos,
                                 expert_labels=expert_labels, progress=False)

    eval_env = make_env(env_cfg, num_envs=int(cfg.eval.rollouts), horizon=int(cfg.eval.horizon),
                        demos=eval_demos, progress=False, workers=int(cfg.eval.workers))
    bar = None
    ctx = base.Context(dataset=dataset, obs_dim=eval_env.observation_spec["observation"].shape[-1],
                       act_dim=eval_env.action_spec.shape[-1], seed=seed, log=log_training,
                       progress=lambda step: bar.train(step), env_factory=env_factory,
                       train_horizon=int(cfg.eval.train_horizon), device=device,
                       precision=str(cfg.precision), policy_block=int(cfg.eval.policy_block))
    torch.manual_seed(seeding.torch_seed(seed, Purpose.NETWORK_INIT))  # network initialisation
    algo = base.build(algo_cfg, ctx)
    policy = algo.acting_policy()
    schedule = evaluation_steps(algo.total_steps, int(cfg.eval.num_evals))
    try:
        state = checkpoint.load(ckpt_path)
    except checkpoint.CheckpointError as err:
        raise ConfigError(str(err)) from None
    evaluations, train_wall, code = [], 0.0, []
    if state is not None:
        if (run_dir / "best.pt").exists() and not policy_file.is_policy_folder(
                run_dir / policy_file.FOLDER):  # a run begun before policy folders: its best, as data
            policy_file.convert_legacy(run_dir, cfg)
        algo.load_state_dict(state["algo"])
        checkpoint.set_rng_state(state["rng"])
        evaluations, train_wall = state["evaluations"], state["train_wall_s"]
        collection.update(state.get("collection", {}))
        code = state.get("code", [])  # runs checkpointed before code was recorded: []
        cut_csv_logs(run_dir, algo.step)  # what was logged after the checkpoint comes again
        log.info("resuming %s at step %d (%d evaluations done)", run_dir, algo.step, len(evaluations))
    if (version := provenance.code_version()) not in code:  # one record per code that trained it
        code.append(version)
    bar = RunProgress(algo.total_steps, len(schedule), getattr(algo, "unit", "steps"),
                      step=algo.step, train_wall_s=train_wall,
                      eval_walls=[e["wall_s"] for e in evaluations],
                      eval_max_steps=int(cfg.eval.rollouts) * int(cfg.eval.horizon),
                      desc=f"{cfg.algo.name} {env_cfg.name} seed {seed}",
                      enabled=bool(cfg.progress))
    def save_checkpoint() -> None:
        checkpoint.save({"algo": algo.state_dict(), "rng": checkpoint.rng_state(),
                         "evaluations": evaluations, "train_wall_s": train_wall,
                         "collection": collection, "code": code}, ckpt_path)

    try:
        for k, target in enumerate(schedule):
            if k < len(evaluations):
                continue
            bar.start_training()
            every = int(cfg.checkpoint_every)
            while algo.step < target:  # extra checkpoints between evaluations: a kill costs less
                t0 = time.perf_counter()
                algo.train_until(min(target, algo.step + every) if every else target)
                train_wall += time.perf_counter() - t0
                if every and algo.step < target:
                    save_checkpoint()
            bar.end_training(train_wall)
            bar.start_eval(k)
            keep_all = bool(cfg.eval.save_all_rollouts)
            ev = scheduled_evaluation(eval_env, policy, seed, k, on_step=bar.eval_step,
                                      keep_samples=bool(cfg.eval.save_best_rollouts) or keep_all)
            bar.end_eval(ev["wall_s"])
            ev["step"] = target
            ev["train_wall_s"] = train_wall  # training time spent to reach this policy
            ev["training"] = dict(last_training)  # e.g. GAIL's discriminator and TRPO records
            since = [i for i, s in enumerate(collection["step"])
                     if s > (evaluations[-1]["step"] if evaluations else 0)]
            if since:  # the collections since the last evaluation, in one line of means
                ev["collection"] = {"iterations": len(since), **{
                    key.split("/", 1)[1]: float(np.mean([collection[key][i] for i in since]))
                    for key in TRUTH_KEYS}}
            modes = algo.action_modes()
            if cfg.eval.other_mode and len(modes) > 1:  # same starts and streams, other mode
                ev["mode"] = modes[0]
                other = scheduled_evaluation(eval_env, algo.acting_policy(modes[1]), seed, k,
                                             keep_samples=False)
                ev["other_mode"] = other_mode_record(modes[1], other)
                logger({f"eval_{modes[1]}/{m}": other[m]
                        for m in ("return_mean", "success_rate")}, target)
            ev["device"] = computed_on
            if heldout is not None:
                ev["validation"] = validate(algo, heldout, k)
                logger(ev["validation"], target)
            samples = ev.pop("samples", None)
            ev["eval_index"] = k
            if keep_all and samples is not None:  # what sweeps.failures --eval k reads
                (run_dir / "rollouts").mkdir(exist_ok=True)
                with atomic_write(run_dir / "rollouts" / f"eval{k}.npz") as tmp:
                    np.savez_compressed(tmp, step=target, successes=np.asarray(ev["successes"]),
                                        **samples)
            best_so_far = max((e["return_mean"] for e in evaluations), default=-np.inf)
            if ev["return_mean"] > best_so_far:  # the policy behind the number tables report
                policy_file.save_policy(run_dir / policy_file.FOLDER, algo,
                                        describe(ev, per_rollout=True), code)
                if samples is not None and cfg.eval.save_best_rollouts:
                    with atomic_write(run_dir / "best_rollouts.npz") as tmp:
                        np.savez(tmp, step=target, **samples)
            evaluations.append(ev)
            logger({f"eval/{m}": ev[m] for m in ("return_mean", "return_se", "success_rate",
                                                  "env_steps", "unstable_episodes", "wall_s",
                                                  "train_wall_s", "action_change")}, target)
            log.info("eval %d/%d at step %d: return %.2f +- %.2f, success %.0f%%, unstable %d",
                     k + 1, len(schedule), target, ev["return_mean"], ev["return_se"],
                     100 * ev["success_rate"], ev["unstable_episodes"])
            if "other_mode" in ev:
                om = ev["other_mode"]
                log.info("eval %d/%d at step %d acting by its %s: return %.2f, success %.0f%%",
                         k + 1, len(schedule), target, om["mode"], om["return_mean"],
                         100 * om["success_rate"])
            save_checkpoint()
            if 0 < int(cfg.stop_after_evals) <= len(evaluations) < len(schedule):
                log.info("stopped after %d of %d evaluations (stop_after_evals); the same command "
                         "without it continues from %s", len(evaluations), len(schedule), ckpt_path)
                return float(max(e["return_mean"] for e in evaluations))
    finally:
        bar.close()
        algo.close()
        eval_env.close()  # a split env's worker processes end here
    best = max(evaluations, key=lambda e: e["return_mean"])
    results = {
        "algorithm": cfg.algo.name, "env": env_cfg.name, "scene": env_cfg.scene.variant,
        "demos": int(cfg.demos), "seed": seed, "budget": budget, "eval_starts": str(cfg.eval.starts),
        "device": str(device), "precision": str(cfg.precision), "numerics": numerics,
        "device_record": computed_on,
        "evaluations": [describe(e) for e in evaluations],
        "best": describe(best, per_rollout=True), "train_wall_s": train_wall,
        "rollouts": int(cfg.eval.rollouts), "horizon": int(cfg.eval.horizon),
        "unstable_episodes": sum(e["unstable_episodes"] for e in evaluations),
        "dataset": str(dataset.folder),
        "dataset_identity": dataset.identity(),  # the whole dataset file, not only the first demos
        # the demos' own step-to-step velocity change, beside each evaluation's `action_change`
        "demos_action_change": action_change(dataset.data["action"].numpy(),
                                             dataset.data["episode"].numpy()),
        "experiment": experiment_choice(hydra_cfg),
        "overrides": list(hydra_cfg.overrides.task),
        "study": cfg.get("study"), "trial": cfg.get("trial"),
        "sensitivity": perturbation,
        "collection": collection if collection["step"] else None,
        "code": code,
    }
    write_json_atomic(run_dir / "results.json", results)
    logger.hparams(hparam_record(cfg, budget), {"hparam/best_return": float(best["return_mean"]),
                                                "hparam/best_success": float(best["success_rate"])})
    if cfg.eval.video:
        record_best_rollout(run_dir)
    log.info("best evaluation %d/%d at step %d: return %.2f +- %.2f, success %.0f%%; the run: %s",
             best["eval_index"] + 1, len(evaluations), best["step"], best["return_mean"],
             best["return_se"], 100 * best["success_rate"], run_dir)
    return float(best["return_mean"])


def record_best_rollout(run_dir: Path) -> None:
    """`eval.video=true`: the best evaluation's first rollout as mp4 + PNG strip, rendered by
    video.py in its own process (rendering stays out of training; a failure costs the video,
    not the finished run)."""
    r = subprocess.run([sys.executable, str(Path(__file__).with_name("video.py")), f"run={run_dir}",
                        "rollouts=1"], capture_output=True, text=True)
    if r.returncode != 0:
        log.error("eval.video: no video of %s: %s", run_dir, (r.stderr or r.stdout).strip()[-500:])


def experiment_choice(hydra_cfg) -> str | None:
    """The `experiment=` of a run; Hydra records no choice for a list (`experiment=[a,b]`)."""
    choice = hydra_cfg.runtime.choices.get("experiment")
    if choice is None:
        given = [o.split("=", 1)[1] for o in hydra_cfg.overrides.task if o.startswith("experiment=")]
        choice = given[-1] if given else None
    return choice


class JobFailed(RuntimeError):
    """One job of a multirun failed; the message names its overrides."""


def check_composed(cfg: DictConfig) -> None:
    """Everything that can be checked before Hydra makes the run folder."""
    sensitivity.apply_row(cfg)
    check_config(cfg)
    validate_env_config(cfg.env)


# what a job writes in its run folder before the run itself starts: Hydra's log, the lock
JOB_FILES = ("train.log", run_folder_lock.LOCK_NAME)
# besides them, what a multirun leaves in the folder of a job that failed (run again: redone)
NOT_A_RUN = JOB_FILES + ("failed.json",)


def check_run_folder_is_ours(run_dir: Path) -> None:
    """A folder that holds no run (no config.yaml) but other things is someone else's: it is
    never written into (its files could be overwritten, or mistaken for this run's)."""
    if (run_dir / "config.yaml").exists():
        return
    if (run_dir / "checkpoint.pt").exists():
        raise ConfigError(f"{run_dir} holds a checkpoint.pt without the config.yaml that made it, so "
                          f"which settings wrote it cannot be told: it is not resumed; put its "
                          f"config.yaml back, or give this run another folder")
    other = sorted(p.name for p in run_dir.iterdir() if p.name not in NOT_A_RUN)
    if other:
        shown = ", ".join(other[:4]) + (", ..." if len(other) > 4 else "")
        raise ConfigError(f"{run_dir} is not empty and holds no run of train.py (it has {shown}): "
                          f"give the run an empty or new folder (hydra.run.dir=<dir> or "
                          f"run_tag=<label>)")


STARTED = time.time()  # this process's start: what a log begun after it is this job's


def log_begun_by_this_job(path: Path) -> bool:
    """Whether Hydra's log `path` was begun by this process (its first line's time is not
    earlier): a log that was there before holds someone's history."""
    import datetime

    try:
        with open(path) as f:
            first = f.readline()
        if not first:
            return path.stat().st_mtime >= STARTED - 2.0
        stamp = datetime.datetime.strptime(first[1:24], "%Y-%m-%d %H:%M:%S,%f").timestamp()
    except (OSError, ValueError):
        return False
    return stamp >= STARTED - 2.0


MADE_HERE = {run_folder_lock.LOCK_NAME}  # the job files this process created (train.log: see below)


def remove_if_empty(run_dir: Path) -> None:
    """After a job that failed before its run started: remove what this job wrote there
    (Hydra's log if this process began it, the lock file if it made it), then the folder if
    nothing else is in it, so that it is never counted as an unfinished run. Nothing else is
    ever removed."""
    if not run_dir.is_dir() or (run_dir / "config.yaml").exists():
        return
    ours = set(MADE_HERE)
    if log_begun_by_this_job(run_dir / "train.log"):
        ours.add("train.log")
    for name in ours:
        p = run_dir / name
        if p.is_file() and not p.is_symlink():
            p.unlink()
    try:
        run_dir.rmdir()  # only if empty
    except OSError:
        pass


@cli.hydra_entry(CONF_DIR, "python train.py", __doc__, check=check_composed, groups=True)
def main(cfg: DictConfig) -> float:
    try:
        return run(cfg)
    except ValueError as err:  # ConfigError, DatasetError, bad env config: a clear message
        hc = HydraConfig.get()
        if hc.mode != RunMode.MULTIRUN:
            if not isinstance(err, RunBusy):  # the folder is another process's
                remove_if_empty(Path(hc.runtime.output_dir))
            cli.fail(str(err))
        # a multirun goes on with the other jobs; this one is recorded where its results
        # would have been, and Hydra reports it (with the overrides) when the sweep ends
        overrides = list(hc.overrides.task)
        run_dir = Path(hc.runtime.output_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        # a finished run's folder, or one another process works in, stays as it is
        if not (run_dir / "results.json").exists() and not isinstance(err, RunBusy):
            (run_dir / "failed.json").write_text(json.dumps(
                {"overrides": overrides, "error": str(err), "job": hc.job.num}, indent=1))
        log.error("job %s [%s] failed: %s", hc.job.num, " ".join(overrides), err)
        raise JobFailed(f"job {hc.job.num} [{' '.join(overrides)}] failed: {err}") from err


if __name__ == "__main__":
    main()
