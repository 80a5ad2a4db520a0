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

import functools
import json
import logging
import multiprocessing as mp
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import bimanual  # noqa: F401  (first: headless rendering, then torch before MuJoCo's renderer)
import numpy as np  # noqa: E402
import torch  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from hydra.types import RunMode  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from algorithms.common import base, checkpoint  # noqa: E402
from algorithms.common.evaluation import evaluation_steps, scheduled_evaluation  # noqa: E402
from algorithms.common.progress import RunProgress  # noqa: E402
from algorithms.common.numerics import PRECISIONS, configure, device_record  # noqa: E402
from algorithms.common.validation import validate  # noqa: E402
from bimanual import cli, provenance, seeding  # noqa: E402
from bimanual.config import CONF_DIR  # noqa: E402
from bimanual.files import atomic_write, write_json_atomic  # noqa: E402
from bimanual.seeding import Purpose  # noqa: E402
from bimanual.stats import json_number  # noqa: E402
from sweeps import sensitivity  # noqa: E402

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
    if base.algorithm_class(algo).learns_from_demos:
        return counts
    return str(max(int(c) for c in str(counts).split(",")))


OmegaConf.register_new_resolver("protocol_demos", protocol_demos, replace=True)
log = logging.getLogger("train")


class ConfigError(ValueError):
    """A setting that cannot work; raised before any training."""


DEVICES = "auto | cpu | cuda | cuda:N"


def check_eval_workers(rollouts: int, workers: int) -> None:
    """Each evaluation process steps the same share of the rollouts."""
    if workers < 1:
        raise ConfigError(f"eval.workers={workers} must be >= 1")
    if rollouts % workers:
        raise ConfigError(f"eval.rollouts={rollouts} must be a multiple of eval.workers={workers} "
                          f"(each process steps the same share)")


INTEGER_KEYS = ("demos", "seed", "threads", "eval.num_evals", "eval.rollouts", "eval.workers",
                "eval.policy_block", "eval.val_rows", "eval.horizon", "eval.train_horizon")


def check_config(cfg: DictConfig) -> base.AlgoConfig:
    """Impossible settings fail here, naming the key and the fix: the algorithm's own keys
    through its typed config, the shared ones below. Returns the typed algorithm config."""
    for key in INTEGER_KEYS:
        value = OmegaConf.select(cfg, key)
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{key}={value!r} must be an integer")
    algo = base.typed_config(cfg.algo)
    if cfg.demos < 1:
        raise ConfigError(f"demos={cfg.demos} must be >= 1")
    if cfg.seed < 0:
        raise ConfigError(f"seed={cfg.seed} must be >= 0")
    for key in ("num_evals", "rollouts", "horizon"):
        if cfg.eval[key] < 1:
            raise ConfigError(f"eval.{key}={cfg.eval[key]} must be >= 1")
    check_eval_workers(int(cfg.eval.rollouts), int(cfg.eval.workers))
    if int(cfg.eval.policy_block) < 1:
        raise ConfigError(f"eval.policy_block={cfg.eval.policy_block} must be >= 1 (rollouts per "
                          f"network call while acting; 10 by default)")
    if cfg.eval.starts not in EVAL_STARTS:
        raise ConfigError(f"eval.starts={cfg.eval.starts!r} is not a valid choice; valid: "
                          f"{', '.join(EVAL_STARTS)} (train: the training demos' starts, as the "
                          f"paper; val: held-out validation demos)")
    if str(cfg.precision) not in PRECISIONS:
        raise ConfigError(f"precision={cfg.precision!r}; valid: {', '.join(PRECISIONS)}")
    if cfg.threads < 1:
        raise ConfigError(f"threads={cfg.threads} must be >= 1")
    resolve_device(str(cfg.device))
    return algo


def resolve_device(name: str) -> torch.device:
    """`auto` = CUDA when available, else CPU; an unavailable CUDA device is an error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError as err:
        raise ConfigError(f"device={name!r} is not a device; valid: {DEVICES}") from err
    if dev.type not in ("cpu", "cuda"):
        raise ConfigError(f"device={name!r}; valid: {DEVICES}")
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"device={name} but this machine has no CUDA device; use device=cpu "
                              f"or device=auto")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ConfigError(f"device={name} but only {torch.cuda.device_count()} CUDA device(s)")
    return dev


EVAL_STARTS = ("train", "val")
# keys that may change between a run and its resume (a GPU run may resume on a CPU)
RESUMABLE_KEYS = ("threads", "logger", "progress", "device")
# settings added after runs were already on disk, with the value that behaves as those runs
# did: a saved config without them still matches when they have this value
ADDED_SETTINGS = {("eval", "workers"): 1, ("algo", "workers"): 1, ("eval", "save_all_rollouts"): False}


# ------------------------------------------------------------------------------ pieces
def load_expert_data(cfg, env_cfg):
    from bimanual.dataset import dataset_dir, load_dataset
    from bimanual.demos import config_fingerprint

    folder = dataset_dir(cfg.data.root, env_cfg.name, "train", env_cfg.scene.variant)
    ensure_split(cfg, env_cfg, "train", max(int(cfg.demos), int(cfg.data.generate_n)))
    return load_dataset(folder, n_episodes=int(cfg.demos),
                        expect_fingerprint=config_fingerprint(env_cfg, with_noise=True))


def load_heldout(cfg, env_cfg, dataset):
    """The validation split's expert transitions for `eval.validation` (generated on first
    use, as `eval.starts=val` generates its demos), or None when it is off."""
    from algorithms.common.validation import HeldOut
    from bimanual.dataset import dataset_dir, load_dataset
    from bimanual.demos import config_fingerprint

    if not cfg.eval.validation:
        return None
    if int(cfg.eval.val_rows) < 1:
        raise ConfigError(f"eval.val_rows={cfg.eval.val_rows} must be >= 1 (or set "
                          f"eval.validation=false)")
    ensure_split(cfg, env_cfg, "val", int(cfg.data.generate_n_val))
    val = load_dataset(dataset_dir(cfg.data.root, env_cfg.name, "val", env_cfg.scene.variant),
                       expect_fingerprint=config_fingerprint(env_cfg, with_noise=True))
    return HeldOut.from_data(val.data, dataset.data["action"], int(cfg.eval.val_rows))


def ensure_split(cfg, env_cfg, split: str, n: int) -> None:
    """Generate a missing dataset split (safe when concurrent jobs need the same one)."""
    from bimanual.dataset import dataset_dir
    from bimanual.demos import ensure_dataset

    folder = dataset_dir(cfg.data.root, env_cfg.name, split, env_cfg.scene.variant)
    if (folder / "meta.json").exists():
        return
    if not cfg.data.generate_if_missing:
        raise ConfigError(f"no dataset at {folder}; generate it with `python -m bimanual.demos "
                          f"env={env_cfg.name} scene={env_cfg.scene.variant} n={n}` or set "
                          f"data.generate_if_missing=true")
    log.info("dataset %s is missing: generating %d expert episodes (or waiting for the job "
             "that is)", folder, n)
    ensure_dataset(env_cfg, split, n, cfg.data.root, cfg.data.originals, seed=0,
                   workers=int(cfg.data.workers), lock_timeout_s=float(cfg.data.lock_timeout_s))


def start_demos(cfg, env_cfg, dataset, split: str):
    """The original demos of a split whose post-grasp states start episodes: `train` (the
    training demos; training rollouts and, as in the paper, evaluation) or `val` (held out)."""
    from bimanual.course import load_demos
    from bimanual.demos import config_fingerprint

    if split == "val":
        ensure_split(cfg, env_cfg, "val", int(cfg.data.generate_n_val))
        tag = config_fingerprint(env_cfg)  # validation demos are always our own
    else:
        tag = "imported" if dataset.meta.get("imported") else config_fingerprint(env_cfg)
    return load_demos(Path(cfg.data.originals) / tag / f"{split}.npz")


def check_resumable(run_dir: Path, cfg: DictConfig) -> None:
    """A run directory is continued (or, finished, kept by a sweep) only by the config that
    wrote it (threads/logger may differ)."""
    saved_path = run_dir / "config.yaml"
    if not saved_path.exists():
        return
    saved = OmegaConf.to_container(OmegaConf.load(saved_path))
    now = OmegaConf.to_container(OmegaConf.create(OmegaConf.to_yaml(cfg, resolve=True)))
    if "budget" not in saved:  # runs from before the budget was a setting: it is in their path
        saved["budget"] = now.get("budget")
    for (group, key), value in ADDED_SETTINGS.items():
        if (isinstance(saved.get(group), dict) and key not in saved[group]
                and now.get(group, {}).get(key) == value):
            saved[group][key] = value
    diff = sorted(k for k in set(saved) | set(now)
                  if k not in RESUMABLE_KEYS and saved.get(k) != now.get(k))
    if diff:
        raise ConfigError(f"{run_dir} holds a run made with other settings "
                          f"(differs in: {', '.join(diff)}); resume it with its own settings, "
                          f"pass run_tag=<label> for a new run, or delete the folder")


class Loggers:
    """TorchRL loggers side by side: CSV always, wandb (offline by default), TensorBoard."""

    def __init__(self, cfg, run_dir: Path, name: str):
        from torchrl.record.loggers import CSVLogger

        self.backends = []
        for b in cfg.logger.backends:
            if b == "csv":
                self.backends.append(CSVLogger(name, log_dir=str(run_dir / "logs")))
            elif b == "wandb":
                if os.environ.get("WANDB_MODE") == "disabled":
                    continue
                from torchrl.record.loggers import WandbLogger
                self.backends.append(WandbLogger(name, offline=os.environ.get("WANDB_MODE") != "online",
                                                 save_dir=str(run_dir), project=cfg.logger.project,
                                                 config=OmegaConf.to_container(cfg, resolve=True)))
            elif b == "tensorboard":
                from torchrl.record.loggers import TensorboardLogger
                self.backends.append(TensorboardLogger(name, log_dir=str(run_dir / "tensorboard")))
            else:
                raise ConfigError(f"unknown logger backend {b!r}; valid: csv, wandb, tensorboard")

    def __call__(self, metrics: dict, step: int) -> None:
        for b in self.backends:
            for k, v in metrics.items():
                b.log_scalar(k, float(v), step=step)

    def hparams(self, params: dict, metrics: dict) -> None:
        """The run's record for TensorBoard's HParams table (settings beside their outcome);
        wandb keeps the whole config already, CSV has results.json beside it."""
        from torchrl.record.loggers import TensorboardLogger

        flat = {k: v if isinstance(v, (int, float, str, bool)) else str(v) for k, v in params.items()}
        for b in self.backends:
            if isinstance(b, TensorboardLogger):
                b.experiment.add_hparams(flat, metrics, run_name=".")
                b.experiment.flush()


def hparam_record(cfg: DictConfig, budget: str) -> dict:
    """What the HParams table compares runs by: the protocol's keys and every algorithm key."""
    algo = OmegaConf.to_container(cfg.algo, resolve=True)
    return {"algo": cfg.algo.name, "env": cfg.env.name, "demos": int(cfg.demos),
            "seed": int(cfg.seed), "budget": budget,
            **{f"algo.{k}": v for k, v in algo.items() if k != "name"}}


EVAL_KEYS = ("step", "return_mean", "return_se", "success_rate", "env_steps", "wall_s",
             "train_wall_s", "unstable_episodes", "invalid_rotations", "singular_steps",
             "training", "validation", "device")
ROLLOUT_KEYS = ("eval_index", "returns", "lengths", "successes")  # per rollout, for the best


def describe(evaluation: dict, per_rollout: bool = False) -> dict:
    """The evaluation's record for results.json: JSON-valid, so `return_se` (NaN for a single
    rollout: no spread can be estimated) is written as null."""
    keys = EVAL_KEYS + (ROLLOUT_KEYS if per_rollout else ())
    out = {k: evaluation[k] for k in keys if k in evaluation}  # a re-evaluation has no training
    if "return_se" in out:
        out["return_se"] = json_number(out["return_se"])
    return out


# ----------------------------------------------------------------------------------- run
def run(cfg: DictConfig) -> float:
    from bimanual import make_env
    from bimanual.config import validate_env_config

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
    if ckpt_path.exists():
        check_resumable(run_dir, cfg)
    device = resolve_device(str(cfg.device))
    if device.type == "cpu":
        torch.set_num_threads(int(cfg.threads))
    numerics = configure(device, str(cfg.precision))
    computed_on = device_record(device)
    seed = int(cfg.seed)
    np.random.seed(seeding.torch_seed(seed, Purpose.NETWORK_INIT) % 2**32)
    env_cfg = validate_env_config(cfg.env)
    dataset = load_expert_data(cfg, env_cfg)
    train_demos = start_demos(cfg, env_cfg, dataset, "train")
    eval_demos = start_demos(cfg, env_cfg, dataset, cfg.eval.starts)
    heldout = load_heldout(cfg, env_cfg, dataset)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    name = f"{cfg.algo.name}-{env_cfg.name}-demos{cfg.demos}-seed{seed}"
    logger = Loggers(cfg, run_dir, name)
    last_training: dict = {}  # the algorithm's latest logged metrics, kept with each evaluation

    def log_training(metrics: dict, step: int) -> None:
        last_training.update({k: float(v) for k, v in metrics.items()})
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
    state = checkpoint.load(ckpt_path)
    evaluations, train_wall, code = [], 0.0, []
    if state is not None:
        algo.load_state_dict(state["algo"])
        checkpoint.set_rng_state(state["rng"])
        evaluations, train_wall = state["evaluations"], state["train_wall_s"]
        code = state.get("code", [])  # runs checkpointed before code was recorded: []
        log.info("resuming %s at step %d (%d evaluations done)", run_dir, algo.step, len(evaluations))
    if (version := provenance.code_version()) not in code:  # one record per code that trained it
        code.append(version)
    bar = RunProgress(algo.total_steps, len(schedule), getattr(algo, "unit", "steps"),
                      step=algo.step, train_wall_s=train_wall,
                      eval_walls=[e["wall_s"] for e in evaluations],
                      eval_max_steps=int(cfg.eval.rollouts) * int(cfg.eval.horizon),
                      desc=f"{cfg.algo.name} {env_cfg.name} seed {seed}",
                      enabled=bool(cfg.progress))
    try:
        for k, target in enumerate(schedule):
            if k < len(evaluations):
                continue
            t0 = time.perf_counter()
            bar.start_training()
            algo.train_until(target)
            train_wall += time.perf_counter() - t0
            bar.end_training(train_wall)
            bar.start_eval(k)
            keep_all = bool(cfg.eval.save_all_rollouts)
            ev = scheduled_evaluation(eval_env, policy, seed, k, on_step=bar.eval_step,
                                      keep_samples=bool(cfg.eval.save_best_rollouts) or keep_all)
            bar.end_eval(ev["wall_s"])
            ev["step"] = target
            ev["train_wall_s"] = train_wall  # training time spent to reach this policy
            ev["training"] = dict(last_training)  # e.g. GAIL's discriminator and TRPO records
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
                checkpoint.save({"algorithm": cfg.algo.name, "acting": algo.acting_state_dict(),
                                 "evaluation": ev, "code": list(code)}, run_dir / "best.pt")
                if samples is not None and cfg.eval.save_best_rollouts:
                    with atomic_write(run_dir / "best_rollouts.npz") as tmp:
                        np.savez(tmp, step=target, **samples)
            evaluations.append(ev)
            logger({f"eval/{m}": ev[m] for m in ("return_mean", "return_se", "success_rate",
                                                  "env_steps", "unstable_episodes", "wall_s",
                                                  "train_wall_s")}, target)
            log.info("eval %d/%d at step %d: return %.2f +- %.2f, success %.0f%%, unstable %d",
                     k + 1, len(schedule), target, ev["return_mean"], ev["return_se"],
                     100 * ev["success_rate"], ev["unstable_episodes"])
            checkpoint.save({"algo": algo.state_dict(), "rng": checkpoint.rng_state(),
                             "evaluations": evaluations, "train_wall_s": train_wall,
                             "code": code}, ckpt_path)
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
        "experiment": experiment_choice(hydra_cfg),
        "overrides": list(hydra_cfg.overrides.task),
        "study": cfg.get("study"), "trial": cfg.get("trial"),
        "sensitivity": perturbation,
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
    from bimanual.config import validate_env_config

    sensitivity.apply_row(cfg)
    check_config(cfg)
    validate_env_config(cfg.env)


def remove_if_empty(run_dir: Path) -> None:
    """A run folder that holds only Hydra's log of a job that failed before training is
    removed, so that it is never counted as an unfinished run."""
    if run_dir.is_dir() and all(p.suffix == ".log" for p in run_dir.iterdir()):
        shutil.rmtree(run_dir, ignore_errors=True)


@cli.hydra_entry(CONF_DIR, "python train.py", __doc__, check=check_composed, groups=True)
def main(cfg: DictConfig) -> float:
    try:
        return run(cfg)
    except ValueError as err:  # ConfigError, DatasetError, bad env config: a clear message
        hc = HydraConfig.get()
        if hc.mode != RunMode.MULTIRUN:
            remove_if_empty(Path(hc.runtime.output_dir))
            cli.fail(str(err))
        # a multirun goes on with the other jobs; this one is recorded where its results
        # would have been, and Hydra reports it (with the overrides) when the sweep ends
        overrides = list(hc.overrides.task)
        run_dir = Path(hc.runtime.output_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        if not (run_dir / "results.json").exists():  # a finished run's folder stays as it is
            (run_dir / "failed.json").write_text(json.dumps(
                {"overrides": overrides, "error": str(err), "job": hc.job.num}, indent=1))
        log.error("job %s [%s] failed: %s", hc.job.num, " ".join(overrides), err)
        raise JobFailed(f"job {hc.job.num} [{' '.join(overrides)}] failed: {err}") from err


if __name__ == "__main__":
    main()
