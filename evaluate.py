"""Evaluate a saved policy of a training run again, exactly, in any environment.

    python evaluate.py run=outputs/runs/bc/zero_noise/paper/demos200_seed0          # policy/
    python evaluate.py run=<run dir> ckpt=last rollouts=100                          # tighter CI
    python evaluate.py run=<run dir> env=high_noise                                  # transfer
    python evaluate.py run=<run dir> eval.starts=val seed=7 device=cpu
    python evaluate.py policy=my_policies:make_policy env=high_noise   # one trained elsewhere

The algorithm's acting policy is rebuilt, with none of the training data, from the run's
`policy/` (the policy of the best evaluation, the number every table reports: a safetensors
file and its config) or `checkpoint.pt` (the last one), and evaluated with `train.py`'s
batched protocol, from the run's evaluation starts (local original demos whose checksums are
the run's, else regenerated from `starts.json`'s seeds). Evaluation k
of seed S draws rollout i from the streams (S, EVALUATION, k, i) and (S, POLICY_SAMPLING, k, i),
so with the run's seed, starts and level the stored evaluation is reproduced rollout for
rollout, whatever the number of rollouts or processes: `rollouts=N` keeps the first
min(N, stored) and adds others. The result goes to
`<run>/eval/<name>.json`; nothing else in the run directory is written.

`policy=<module:factory>` scores a policy trained elsewhere instead (any object with
`reset(n)` and `act(observation) -> action`, `bimanual.benchmark`; `policy=lerobot:<folder>`:
a LeRobot `pretrained_model` folder, in the interop venv) under the same protocol and
writes its record, marked external, where `sweeps.report` places it in the tables
(docs/evaluate-your-own-policy.md).
"""
from __future__ import annotations

import bimanual  # noqa: F401  (first: pins the CPU numerics before numpy and torch load)

from pathlib import Path

# light imports only: `--help` and a bad setting answer before torch or MuJoCo load
from omegaconf import DictConfig

from algorithms.common.run_settings import (EVAL_STARTS, ConfigError, check_eval_workers,
                                            check_label, check_run_folder)
from bimanual import cli
from bimanual.config import CONF_ROOT


def evaluate(cfg: DictConfig) -> dict:
    if (cfg.run is None) == (cfg.policy is None):
        raise ConfigError("give run=<run dir> (a policy of this project) or policy=<module:factory> "
                          "(one trained elsewhere), not both and not neither")
    if cfg.policy is not None:
        return evaluate_external(cfg)
    run_dir = Path(str(cfg.run))
    if cfg.rollouts is not None and int(cfg.rollouts) < 1:
        raise ConfigError(f"rollouts={cfg.rollouts} must be >= 1")
    if cfg.eval.starts is not None and str(cfg.eval.starts) not in EVAL_STARTS:
        raise ConfigError(f"eval.starts={cfg.eval.starts!r}; valid: {', '.join(EVAL_STARTS)}")
    if cfg.name is not None:
        check_label("name", cfg.name)
    check_run_folder(run_dir, str(cfg.ckpt))
    # the heavy libraries, now that the settings are known to work
    from algorithms.common.evaluation import describe, scheduled_evaluation
    from algorithms.common.numerics import device_record
    from algorithms.common.restore import compare, restore_policy
    from algorithms.common.run_data import evaluation_starts
    from bimanual import make_env, provenance
    from bimanual.config import load_env_config
    from bimanual.files import write_json_atomic

    algo, run_cfg, train_env_cfg, stored = restore_policy(run_dir, str(cfg.ckpt), cfg.device)
    starts_split = str(cfg.eval.starts or run_cfg.eval.starts)
    eval_env_cfg = (train_env_cfg if cfg.env is None else
                    load_env_config(str(cfg.env), scene=train_env_cfg.scene.variant))
    rollouts = int(cfg.rollouts or run_cfg.eval.rollouts)
    run_workers = int(run_cfg.eval.get("workers", 1))  # runs from before eval.workers: 1
    workers = int(cfg.eval.workers or run_workers)
    check_eval_workers(rollouts, workers)
    seed = int(run_cfg.seed if cfg.seed is None else cfg.seed)
    k = int(stored.get("eval_index", 0))
    # the starts are the same at every noise level: they come from the run's own demos
    starts = evaluation_starts(run_cfg, train_env_cfg, run_dir, starts_split, seed, k, rollouts)
    env = make_env(eval_env_cfg, num_envs=rollouts, horizon=int(run_cfg.eval.horizon),
                   demos=starts.demos, progress=False, workers=workers)
    device = algo.device
    try:
        ev = scheduled_evaluation(env, algo.acting_policy(), seed, k, keep_samples=False)
    finally:
        env.close()
    ev.update(step=algo.step, eval_index=k)
    # rollout i draws from its own streams: any rollout count or split keeps the stored ones
    same = (seed == int(run_cfg.seed) and starts_split == str(run_cfg.eval.starts)
            and eval_env_cfg.name == train_env_cfg.name and bool(stored.get("returns")))
    result = {"run": str(run_dir), "ckpt": str(cfg.ckpt), "algorithm": algo.name,
              "trained_env": train_env_cfg.name, "env": eval_env_cfg.name,
              "eval_starts": starts_split, "starts_source": starts.source,
              "rollouts": rollouts, "workers": workers, "seed": seed, "device": str(device),
              "evaluation": describe(ev, per_rollout=True),
              "stored_evaluation": {k_: stored.get(k_) for k_ in ("step", "return_mean", "success_rate",
                                                                   "code")},
              "same_settings_as_stored": same}
    result["code"] = provenance.code_version()
    result["device_record"] = device_record(device)
    if same:
        result.update(compare(ev, stored, rollouts, starts, result["code"], result["device_record"]))
    name = cfg.name or f"{cfg.ckpt}_{eval_env_cfg.name}_{starts_split}_r{rollouts}_s{seed}"
    out = run_dir / "eval" / f"{name}.json"
    out.parent.mkdir(exist_ok=True)
    write_json_atomic(out, result)
    print(f"{out}: return {ev['return_mean']:.2f} +- {ev['return_se']:.2f}, success "
          f"{100 * ev['success_rate']:.0f}%" + (f"; against the stored evaluation: {result['verdict']}"
                                                if same else ""))
    return result


def evaluate_external(cfg: DictConfig) -> dict:
    """`policy=<module:factory>`: a policy trained elsewhere, scored under the protocol
    (`bimanual.benchmark`), its record written where `sweeps.report` finds it."""
    rollouts = int(cfg.rollouts or 10)
    seed = int(cfg.seed or 0)
    if rollouts < 1 or seed < 0 or int(cfg.demos) < 1:
        raise ConfigError(f"rollouts={rollouts} and demos={cfg.demos} must be >= 1, seed={seed} >= 0")
    if cfg.device is not None:
        raise ConfigError("device= is for run=; a policy given by policy= places itself")
    spec = str(cfg.policy)
    module_name, _, factory_name = spec.partition(":")
    from_lerobot = module_name == "lerobot"  # lerobot:<pretrained_model folder>
    if from_lerobot and not Path(factory_name).is_dir():
        raise ConfigError(f"policy={spec}: {factory_name!r} is not a folder; give "
                          f"policy=lerobot:<output_dir>/checkpoints/<step>/pretrained_model")
    if not module_name or not (from_lerobot or factory_name.isidentifier()):
        raise ConfigError(f"policy={spec!r} is not module:factory (e.g. policy=my_policies:make_policy) "
                          f"or lerobot:<pretrained_model folder>")
    label = str(cfg.label or ("lerobot" if from_lerobot else factory_name))
    for key, value in (("label", label), ("budget", cfg.budget)):
        check_label(key, value)
    env_name = str(cfg.env or "zero_noise")
    out = Path(str(cfg.out) if cfg.out is not None else
               f"outputs/runs/external/{label}/{env_name}/{cfg.budget}/demos{cfg.demos}_seed{seed}")
    if (out / "results.json").exists():
        raise ConfigError(f"{out} holds a record already; it is never overwritten: give out=<folder> "
                          f"or label=<another name>, or delete it")
    import importlib
    import sys

    from algorithms.common.evaluation import describe
    from algorithms.common.policy_file import sha256
    from bimanual import benchmark, provenance
    from bimanual.files import write_json_atomic

    sys.path.insert(0, str(Path.cwd()))  # a module beside the command, as `python -m` finds it
    if from_lerobot:
        from bimanual import lerobot_policy as module

        try:
            policy = module.LeRobotPolicy(factory_name)
        except ValueError as err:
            raise ConfigError(f"policy={spec}: {err}") from None
    else:
        try:
            module = importlib.import_module(module_name)
            factory = getattr(module, factory_name)
        except (ImportError, AttributeError) as err:
            raise ConfigError(f"policy={spec}: {err}") from None
        policy = factory()
    ev = benchmark.evaluate(policy, env=env_name, seed=seed, rollouts=rollouts,
                            workers=int(cfg.eval.workers or 1))
    record = describe(ev, per_rollout=True)
    files = [Path(f) for f in getattr(policy, "files", None) or []]
    module_file = Path(getattr(module, "__file__", "") or "")
    results = {
        "algorithm": label, "env": ev["env"], "scene": ev["scene"], "demos": int(cfg.demos),
        "seed": seed, "budget": str(cfg.budget), "eval_starts": "train", "device": "cpu",
        "evaluations": [record], "best": record, "train_wall_s": None, "rollouts": rollouts,
        "horizon": ev["horizon"],
        "unstable_episodes": ev["unstable_episodes"], "starts": ev["starts"],
        "starts_of": ev["starts_of"],
        "external": {"policy": spec, "module_file": str(module_file) if module_file.name else None,
                     "module_sha256": sha256(module_file) if module_file.is_file() else None,
                     "files": {str(f): sha256(f) for f in files if f.is_file()},
                     "description": getattr(policy, "description", None)},
        "code": [provenance.code_version()],
    }
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "results.json", results)
    print(f"{out / 'results.json'}: {label} at {ev['env']}: return {ev['return_mean']:.2f} +- "
          f"{ev['return_se']:.2f}, success {100 * ev['success_rate']:.0f}% over {rollouts} rollouts "
          f"(evaluation {ev['eval_index']} of seed {seed}; starts: {ev['starts']})")
    return {"evaluation": record, "record": str(out)}


@cli.hydra_entry(CONF_ROOT / "evaluate", "python evaluate.py", __doc__)
def main(cfg: DictConfig) -> float:
    # ConfigError, DatasetError: one line, nothing written
    return float(cli.run_task(evaluate, cfg)["evaluation"]["return_mean"])


if __name__ == "__main__":
    main()
