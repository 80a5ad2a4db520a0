"""A run's settings: checked before anything heavy loads, and compared when a run resumes.

Nothing here imports torch, TorchRL or MuJoCo, so a command with an impossible setting
answers in a fraction of a second; what only the hardware can answer (is there a CUDA
device?) is checked once the run starts (`algorithms.common.numerics.resolve_device`).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from algorithms.config import AlgoConfig, typed_config, with_added_settings
from bimanual.config import SETTINGS_ADDED_SINCE_DATASETS, attempt_limit


class ConfigError(ValueError):
    """A setting that cannot work; raised before any training."""


PRECISIONS = ("32", "tf32", "bf16")
DEVICES = "auto | cpu | cuda | cuda:N"
EVAL_STARTS = ("train", "val")
INTEGER_KEYS = ("demos", "seed", "threads", "checkpoint_every", "stop_after_evals", "eval.num_evals", "eval.rollouts", "eval.workers",
                "eval.policy_block", "eval.val_rows", "eval.horizon", "eval.train_horizon")
# keys that may change between a run and its resume (a GPU run may resume on a CPU)
RESUMABLE_KEYS = ("threads", "logger", "progress", "device", "checkpoint_every",
                  "stop_after_evals")
# settings added after runs were already on disk (their path in the config), with the value
# that behaves as those runs did: a saved config without them still matches at this value
ADDED_SETTINGS = {("eval", "workers"): 1, ("algo", "workers"): 1, ("eval", "save_all_rollouts"): False,
                  ("data", "max_attempts"): None, ("eval", "other_mode"): False,
                  **{("env", "scene", group, key): before
                     for group, key, before in SETTINGS_ADDED_SINCE_DATASETS}}


def _fill_added_settings(saved: dict, now: dict) -> None:
    """Give a saved config the settings added since it was written, where `now` has them at
    the value that behaves as it did."""
    for path, value in ADDED_SETTINGS.items():
        *parents, key = path
        saved_group, now_group = saved, now
        for name in parents:
            saved_group = saved_group.get(name) if isinstance(saved_group, dict) else None
            now_group = now_group.get(name) if isinstance(now_group, dict) else None
        if (isinstance(saved_group, dict) and isinstance(now_group, dict)
                and key not in saved_group and now_group.get(key) == value):
            saved_group[key] = value


def check_device_name(name: str) -> None:
    """The spelling of a device; whether this machine has it is asked when the run starts."""
    if not re.fullmatch(r"auto|cpu|cuda(:\d+)?", name):
        raise ConfigError(f"device={name!r} is not a device; valid: {DEVICES}")


LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9._,+=-]{0,63}")


def check_label(key: str, value) -> None:
    """A label that becomes part of a file or folder name (run_tag, evaluate.py's name): one
    name, never a path, so nothing is written outside the place the command owns."""
    text = str(value)
    if not LABEL.fullmatch(text) or ".." in text:
        raise ConfigError(f"{key}={text!r} is not a label: use up to 64 letters, digits and "
                          f"._,+=- (starting with a letter or digit), no '/' and no '..'")


def check_eval_workers(rollouts: int, workers: int) -> None:
    """Each evaluation process steps the same share of the rollouts."""
    if workers < 1:
        raise ConfigError(f"eval.workers={workers} must be >= 1")
    if rollouts % workers:
        raise ConfigError(f"eval.rollouts={rollouts} must be a multiple of eval.workers={workers} "
                          f"(each process steps the same share)")


def check_config(cfg: DictConfig) -> AlgoConfig:
    """Impossible settings fail here, naming the key and the fix: the algorithm's own keys
    through its typed config, the shared ones below. Returns the typed algorithm config."""
    for key in INTEGER_KEYS:
        value = OmegaConf.select(cfg, key)
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{key}={value!r} must be an integer")
    algo = typed_config(cfg.algo)
    if cfg.demos < 1:
        raise ConfigError(f"demos={cfg.demos} must be >= 1")
    if str(cfg.run_tag):
        check_label("run_tag", cfg.run_tag)
    if cfg.seed < 0:
        raise ConfigError(f"seed={cfg.seed} must be >= 0")
    for key in ("num_evals", "rollouts", "horizon", "train_horizon"):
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
    if cfg.stop_after_evals < 0:
        raise ConfigError(f"stop_after_evals={cfg.stop_after_evals} must be >= 0 (0: run to the "
                          f"end)")
    if cfg.checkpoint_every < 0:
        raise ConfigError(f"checkpoint_every={cfg.checkpoint_every} must be >= 0 (training steps "
                          f"between extra checkpoints; 0: checkpoint at evaluations only)")
    try:
        attempt_limit(max(int(cfg.demos), int(cfg.data.generate_n), int(cfg.data.generate_n_val)),
                      cfg.data.get("max_attempts"))
    except ValueError as err:
        raise ConfigError(f"data.{err}") from err
    check_device_name(str(cfg.device))
    return algo


def check_resumable(run_dir: Path, cfg: DictConfig) -> None:
    """A run directory is continued (or, finished, kept by a sweep) only by the config that
    wrote it (threads/logger may differ)."""
    saved_path = run_dir / "config.yaml"
    if not saved_path.exists():
        return
    saved = OmegaConf.to_container(read_run_config(saved_path))
    now = OmegaConf.to_container(OmegaConf.create(OmegaConf.to_yaml(cfg, resolve=True)))
    if "budget" not in saved:  # runs from before the budget was a setting: it is in their path
        saved["budget"] = now.get("budget")
    _fill_added_settings(saved, now)
    if isinstance(saved.get("algo"), dict):  # the schema's own, for any value now
        saved["algo"] = with_added_settings(saved["algo"])
    diff = sorted(k for k in set(saved) | set(now)
                  if k not in RESUMABLE_KEYS and saved.get(k) != now.get(k))
    if diff:
        raise ConfigError(f"{run_dir} holds a run made with other settings "
                          f"(differs in: {', '.join(diff)}); resume it with its own settings, "
                          f"pass run_tag=<label> for a new run, or delete the folder")


class RunBusy(ConfigError):
    """Another train.py holds the run folder."""


class run_folder_lock:
    """Held while a train.py works in `run_dir`: a second process started on the same folder
    (a campaign relaunched while its runs still go on, the same command in two shells) stops
    at once with a clear message instead of both writing one checkpoint. An OS advisory lock
    (`filelock`) in the folder (`LOCK_NAME`): a holder that dies releases it."""

    LOCK_NAME = ".train.lock"

    def __init__(self, run_dir: Path):
        from filelock import FileLock

        self.run_dir = Path(run_dir)
        self.path = self.run_dir / self.LOCK_NAME
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.lock = FileLock(str(self.path), timeout=0)

    def __enter__(self):
        from filelock import Timeout

        try:
            self.lock.acquire()
        except Timeout as err:
            raise RunBusy(f"{self.run_dir} is in use by another train.py (it holds {self.path}): "
                          f"wait for it to end, or give this run another folder "
                          f"(run_tag=<label> or hydra.run.dir=<dir>)") from err
        return self

    def __exit__(self, *exc):
        self.lock.release()
        return False


def run_folder_busy(run_dir: Path) -> bool:
    """Whether a train.py holds `run_dir` now (`run_folder_lock`), without waiting."""
    if not Path(run_dir).is_dir():
        return False
    try:
        with run_folder_lock(run_dir):
            return False
    except RunBusy:
        return True


CKPTS = {"best": "policy", "last": "checkpoint.pt"}  # best: a policy folder (`policy_file`)
LEGACY_POLICY = "best.pt"  # the best policy before policy folders: converted, never unpickled


def check_run_folder(run_dir: Path, ckpt: str) -> tuple[Path, Path]:
    """(config.yaml, the policy folder or checkpoint) of a run directory of train.py, or a
    ConfigError that says what `run=` names instead (no folder, a folder of runs, a record
    without its policy, a policy in the format before policy folders)."""
    if ckpt not in CKPTS:
        raise ConfigError(f"ckpt={ckpt!r}; valid: {', '.join(CKPTS)}")
    cfg_path, ckpt_path = run_dir / "config.yaml", run_dir / CKPTS[ckpt]
    if not run_dir.is_dir():
        raise ConfigError(f"run={run_dir}: no such directory; give a run directory of train.py "
                          f"(e.g. outputs/runs/bc/zero_noise/paper/demos200_seed0)")
    if not cfg_path.exists():
        # a few levels down only: `run=/` must not walk the whole file system
        inside = sorted(p.parent for depth in ("*", "*/*", "*/*/*", "*/*/*/*", "*/*/*/*/*")
                        for p in run_dir.glob(f"{depth}/config.yaml")
                        if (p.parent / "results.json").exists() or (p.parent / "checkpoint.pt").exists())
        if inside:
            shown = ", ".join(str(p) for p in inside[:3]) + (", ..." if len(inside) > 3 else "")
            raise ConfigError(f"run={run_dir} is a folder of runs ({len(inside)} inside), not a run: "
                              f"pick one, e.g. {shown}")
        raise ConfigError(f"{cfg_path} does not exist: run=<dir> must be a run directory of train.py")
    if not ckpt_path.exists():
        if ckpt == "best" and (run_dir / LEGACY_POLICY).exists():
            raise ConfigError(f"{run_dir / LEGACY_POLICY} is a policy in the format before policy "
                              f"folders; convert it (read as data only) with `python -m "
                              f"sweeps.records --convert {run_dir}`")
        if (run_dir / "results.json").exists():
            raise ConfigError(record_without_policy(run_dir, CKPTS[ckpt]))
        raise ConfigError(f"{ckpt_path} does not exist: this run has no {ckpt!r} checkpoint yet "
                          f"(policy/ is written at its first evaluation)")
    return cfg_path, ckpt_path


def read_run_config(path: Path) -> DictConfig:
    """A run's config.yaml, or one ConfigError naming the file and the reason."""
    from omegaconf.errors import OmegaConfBaseException
    from yaml import YAMLError

    try:
        cfg = OmegaConf.load(path)
        if not isinstance(cfg, DictConfig):
            raise ValueError("it is not a mapping of settings")
        for key in ("algo.name", "env.name", "seed", "eval.horizon", "data.root"):
            if OmegaConf.select(cfg, key, throw_on_missing=True) is None:
                raise ValueError(f"it has no {key}")
    except (OSError, UnicodeDecodeError, YAMLError, OmegaConfBaseException, ValueError) as err:
        raise ConfigError(f"{path} cannot be read as a run's config ("
                          f"{' '.join(str(err).split())[:200]}); it is the config.yaml train.py "
                          f"wrote: restore it from the record, or train the run again") from None
    return cfg


def record_without_policy(run_dir: Path, name: str) -> str:
    """What a finished run's record without `name` is, and how to get its policy."""
    try:
        res = json.loads((run_dir / "results.json").read_text())
        overrides = " ".join(res.get("overrides") or [])
    except (OSError, ValueError, AttributeError):
        overrides = "<the run's settings>"
    return (f"{run_dir} is the record of a finished run (results.json, config.yaml, "
            f"best_rollouts.npz) without its policy ({name}): records keep the policy only when "
            f"it is under 5 MB and never checkpoint.pt. Get the policy by training it again "
            f"with the same command, `python train.py {overrides}`.".replace("  ", " "))
