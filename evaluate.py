"""Evaluate a saved policy of a training run again, exactly, in any environment.

    python evaluate.py run=outputs/runs/bc/zero_noise/paper/demos200_seed0          # best.pt
    python evaluate.py run=<run dir> ckpt=last rollouts=100                          # tighter CI
    python evaluate.py run=<run dir> env=high_noise                                  # transfer
    python evaluate.py run=<run dir> eval.starts=val seed=7 device=cpu

The algorithm's acting policy is rebuilt from the run's own `config.yaml` and the checkpoint
(`best.pt`: the policy of the best evaluation, the number every table reports;
`checkpoint.pt`: the last one) and evaluated with `train.py`'s batched protocol. Evaluation k
of seed S draws rollout i from the streams (S, EVALUATION, k, i) and (S, POLICY_SAMPLING, k, i),
so with the run's seed, starts and level the stored evaluation is reproduced rollout for
rollout, whatever the number of rollouts or processes: `rollouts=N` keeps the first
min(N, stored) and adds others. The result goes to
`<run>/eval/<name>.json`; nothing else in the run directory is written.
"""
from __future__ import annotations

import sys
from pathlib import Path

import bimanual  # noqa: F401  (first: headless rendering, then torch before MuJoCo's renderer)
import torch  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from algorithms.common import base, checkpoint  # noqa: E402
from algorithms.common.evaluation import scheduled_evaluation  # noqa: E402
from algorithms.common.numerics import configure, device_difference, device_record  # noqa: E402
from bimanual import cli, provenance  # noqa: E402
from bimanual.config import CONF_ROOT  # noqa: E402
from bimanual.files import write_json_atomic  # noqa: E402
from train import (EVAL_STARTS, ConfigError, check_eval_workers, describe, load_expert_data,  # noqa: E402
                   resolve_device, start_demos)

CKPTS = {"best": "best.pt", "last": "checkpoint.pt"}


def load_run(run_dir: Path, ckpt: str):
    """(run config, acting state, stored evaluation) or a ConfigError naming the file."""
    if ckpt not in CKPTS:
        raise ConfigError(f"ckpt={ckpt!r}; valid: {', '.join(CKPTS)}")
    cfg_path, ckpt_path = run_dir / "config.yaml", run_dir / CKPTS[ckpt]
    if not run_dir.is_dir():
        raise ConfigError(f"run={run_dir}: no such directory; give a run directory of train.py "
                          f"(e.g. outputs/runs/bc/zero_noise/paper/demos200_seed0)")
    if not cfg_path.exists():
        inside = sorted(p.parent for p in run_dir.rglob("config.yaml"))
        if inside:
            shown = ", ".join(str(p) for p in inside[:3]) + (", ..." if len(inside) > 3 else "")
            raise ConfigError(f"run={run_dir} is a folder of runs ({len(inside)} inside), not a run: "
                              f"pick one, e.g. {shown}")
        raise ConfigError(f"{cfg_path} does not exist: run=<dir> must be a run directory of train.py")
    if not ckpt_path.exists():
        if (run_dir / "results.json").exists():
            raise ConfigError(record_without_policy(run_dir, CKPTS[ckpt]))
        raise ConfigError(f"{ckpt_path} does not exist: this run has no {ckpt!r} checkpoint yet "
                          f"(best.pt is written at its first evaluation)")
    run_cfg = OmegaConf.load(cfg_path)
    try:
        state = checkpoint.load(ckpt_path)
    except Exception as err:  # noqa: BLE001 - any unreadable file is the same problem
        raise ConfigError(f"{ckpt_path} cannot be read ({type(err).__name__}: {err})") from err
    if ckpt == "best":
        if state.get("algorithm") != run_cfg.algo.name:
            raise ConfigError(f"{ckpt_path} holds a {state.get('algorithm')!r} policy but "
                              f"{cfg_path} trains {run_cfg.algo.name!r}")
        stored = state["evaluation"]
    else:
        stored = state["evaluations"][-1]
    # with the code that made it (None for checkpoints from before code was recorded)
    stored = {**stored, "code": state.get("code")}
    return run_cfg, ckpt_path, state["acting" if ckpt == "best" else "algo"], stored


def record_without_policy(run_dir: Path, name: str) -> str:
    """What a finished run's record without `name` is, and how to get its policy."""
    import json

    res = json.loads((run_dir / "results.json").read_text())
    overrides = " ".join(res.get("overrides") or [])
    return (f"{run_dir} is the record of a finished run (results.json, config.yaml, "
            f"best_rollouts.npz) without its policy ({name}): records keep best.pt only when "
            f"it is under 5 MB and never checkpoint.pt. Get the policy by training it again "
            f"with the same command, `python train.py {overrides}`.".replace("  ", " "))


def why_not(stored: dict, code: dict, computed_on: dict) -> list[str]:
    """Why a stored evaluation was not made again here: another device or kernel library,
    another code or library version, or (neither) a bug to report."""
    device = device_difference(stored.get("device"), computed_on)
    if device:
        return device + provenance.differences(stored.get("code"), code)
    return provenance.why_not_reproduced(stored.get("code"), code)


def run_device(stored: dict) -> str:
    """The device a stored evaluation ran on (`cuda` or `cpu`), or the CPU where this machine
    has no CUDA (the re-evaluation then says why it may differ)."""
    kind = (stored.get("device") or {}).get("type", "cpu")
    if kind == "cuda" and not torch.cuda.is_available():
        print("note: the run was evaluated on CUDA; this machine has none, so this runs on the CPU",
              file=sys.stderr)
        return "cpu"
    return kind


def restore_policy(run_dir: Path, ckpt: str = "best", device: str | None = None):
    """The one way to get a trained policy back (evaluation, videos, analyses): the
    algorithm rebuilt from the run's config with the checkpoint's acting state loaded.
    Returns (algorithm, run config, the training env config, dataset, stored evaluation)."""
    from bimanual.config import validate_env_config

    run_cfg, ckpt_path, acting, stored = load_run(run_dir, ckpt)
    dev = resolve_device(run_device(stored) if device in (None, "None") else device)
    if dev.type == "cpu":
        torch.set_num_threads(int(run_cfg.threads))
    configure(dev, str(run_cfg.get("precision", "32")))
    train_env_cfg = validate_env_config(run_cfg.env)
    dataset = load_expert_data(run_cfg, train_env_cfg)  # what the algorithm was built on
    data = dataset.data
    ctx = base.Context(dataset=dataset, obs_dim=data["observation"].shape[-1],
                       act_dim=data["action"].shape[-1], seed=int(run_cfg.seed), device=dev,
                       precision=str(run_cfg.get("precision", "32")),
                       train_horizon=int(run_cfg.eval.train_horizon),
                       policy_block=int(run_cfg.eval.get("policy_block", 10)))
    algo = base.build(base.typed_config(run_cfg.algo), ctx)
    try:
        algo.load_acting_state_dict(acting)
    except (RuntimeError, KeyError, ValueError) as err:
        raise ConfigError(f"{ckpt_path} does not fit the {algo.name} policy that {run_dir}/config.yaml "
                          f"builds (another algorithm or code version?): {err}") from err
    return algo, run_cfg, train_env_cfg, dataset, stored


def evaluate(cfg: DictConfig) -> dict:
    from bimanual import make_env
    from bimanual.config import load_env_config

    run_dir = Path(str(cfg.run))
    if cfg.rollouts is not None and int(cfg.rollouts) < 1:
        raise ConfigError(f"rollouts={cfg.rollouts} must be >= 1")
    if cfg.eval.starts is not None and str(cfg.eval.starts) not in EVAL_STARTS:
        raise ConfigError(f"eval.starts={cfg.eval.starts!r}; valid: {', '.join(EVAL_STARTS)}")
    algo, run_cfg, train_env_cfg, dataset, stored = restore_policy(run_dir, str(cfg.ckpt),
                                                                   cfg.device)
    starts = str(cfg.eval.starts or run_cfg.eval.starts)
    eval_env_cfg = (train_env_cfg if cfg.env is None else
                    load_env_config(str(cfg.env), scene=train_env_cfg.scene.variant))
    demos = start_demos(run_cfg, train_env_cfg, dataset, starts)  # shared by all noise levels
    rollouts = int(cfg.rollouts or run_cfg.eval.rollouts)
    run_workers = int(run_cfg.eval.get("workers", 1))  # runs from before eval.workers: 1
    workers = int(cfg.eval.workers or run_workers)
    check_eval_workers(rollouts, workers)
    env = make_env(eval_env_cfg, num_envs=rollouts, horizon=int(run_cfg.eval.horizon), demos=demos,
                   progress=False, workers=workers)
    device = algo.device
    seed = int(run_cfg.seed if cfg.seed is None else cfg.seed)
    k = int(stored.get("eval_index", 0))
    try:
        ev = scheduled_evaluation(env, algo.acting_policy(), seed, k, keep_samples=False)
    finally:
        env.close()
    ev.update(step=algo.step, eval_index=k)
    # rollout i draws from its own streams: any rollout count or split keeps the stored ones
    stored_returns, stored_lengths = stored.get("returns") or [], stored.get("lengths") or []
    kept = min(rollouts, len(stored_returns))
    same = (seed == int(run_cfg.seed) and starts == str(run_cfg.eval.starts)
            and eval_env_cfg.name == train_env_cfg.name and kept > 0)
    result = {"run": str(run_dir), "ckpt": str(cfg.ckpt), "algorithm": algo.name,
              "trained_env": train_env_cfg.name, "env": eval_env_cfg.name, "eval_starts": starts,
              "rollouts": rollouts, "workers": workers, "seed": seed, "device": str(device),
              "evaluation": describe(ev, per_rollout=True),
              "stored_evaluation": {k_: stored.get(k_) for k_ in ("step", "return_mean", "success_rate",
                                                                   "code")},
              "same_settings_as_stored": same}
    result["code"] = provenance.code_version()
    result["device_record"] = device_record(device)
    if same:
        result["compared_rollouts"] = kept
        result["reproduces_stored"] = (ev["returns"][:kept] == stored_returns[:kept]
                                       and ev["lengths"][:kept] == stored_lengths[:kept])
        if not result["reproduces_stored"]:
            result["why_not"] = why_not(stored, result["code"], result["device_record"])
    name = cfg.name or f"{cfg.ckpt}_{eval_env_cfg.name}_{starts}_r{rollouts}_s{seed}"
    out = run_dir / "eval" / f"{name}.json"
    out.parent.mkdir(exist_ok=True)
    write_json_atomic(out, result)
    print(f"{out}: return {ev['return_mean']:.2f} +- {ev['return_se']:.2f}, success "
          f"{100 * ev['success_rate']:.0f}%" + (
              f", reproduces the stored evaluation's first {kept} rollouts: "
              f"{result['reproduces_stored']}" if same else "")
          + "".join(f"\n  (why not: {w})" for w in result.get("why_not", [])))
    return result


@cli.hydra_entry(CONF_ROOT / "evaluate", "python evaluate.py", __doc__)
def main(cfg: DictConfig) -> float:
    # ConfigError, DatasetError: one line, nothing written
    return float(cli.run_task(evaluate, cfg)["evaluation"]["return_mean"])


if __name__ == "__main__":
    main()
