"""The benchmark's protocol for any policy: the rollouts that score this project's six
algorithms, given to a policy trained anywhere.

    from bimanual import benchmark
    result = benchmark.evaluate(my_policy, env="zero_noise")    # 10 rollouts of 2400 steps
    print(result["success_rate"], result["return_mean"])

A policy is any object with `reset(n)` (n new episodes begin; `reset(n, seeds)` if it takes
per-rollout seeds for its own sampling) and `act(observation) -> action` on batches: numpy
(n, 36) in, (n, 18) out (the observation and action layouts: docs/task.md). Rollout i of
evaluation k under seed S starts from the same original demo, with the same noise, whichever
policy acts: the starts are the training split's demos of the benchmark's expert dataset at
that level (by seed, from its metadata; regenerated where this machine lacks them), drawn by
the stream (S, EVALUATION, k, i) exactly as `train.py`'s evaluation k of seed S draws them;
the horizon, success test and return are the task's. `python evaluate.py policy=<module:factory>`
is the command line, and writes a record that `sweeps.report` places beside the six.

The batched rollout loop itself (`run_evaluation`, `scheduled_evaluation`) lives here too:
training runs evaluate through it.
"""
from __future__ import annotations

import inspect
import json
import time
from pathlib import Path

import numpy as np
import torch

from bimanual.stats import mean_se


def scheduled_evaluation(env, policy, run_seed: int, k: int, **kw) -> dict:
    """Evaluation k of a run: rollout i's start and noise from the run's EVALUATION stream
    (k, i), its policy samples from POLICY_SAMPLING (k, i). So a run, its re-evaluation and its
    videos see the same episodes, rollout i is the same whether 1 or 100 run beside it, and no
    training collection can repeat them."""
    from bimanual import seeding
    from bimanual.seeding import Purpose

    env.reseed(seeding.stream(run_seed, Purpose.EVALUATION, k))
    return run_evaluation(env, policy, seed=seeding.rollout_seeds(
        run_seed, Purpose.POLICY_SAMPLING, k, env.n), **kw)


def run_evaluation(env, policy, seed: int | list[int] = 0, keep_samples: bool = True,
                   on_step=None) -> dict:
    """Roll every simulation of `env` out once with `policy`, the algorithm's acting
    TensorDict module (`observation` in, `action` out, `reset(n, seed)`).

    `seed` seeds the policy's own sampling for these episodes: the n rollouts' seeds, or one
    int they are derived from (the caller seeds the env).
    Besides return, success and steps, the result counts what went wrong: episodes whose
    physics diverged (`unstable_episodes`; the env charged them the worst reward up to the
    horizon), invalid 6-D rotations in the policy's actions and singular OSC steps; and
    `action_change`, the mean |v_t - v_(t-1)| (m/s, per velocity coordinate) of the commanded
    velocities between consecutive steps of a rollout: a policy whose action jumps from step
    to step (a sampler that lands somewhere else each time) shows it beside the demos' own.
    `on_step(steps_so_far)` is called after every batched step (progress display)."""
    from bimanual.task import ACTION_VELOCITY

    n = env.n
    t0 = time.perf_counter()
    before = env.counters()
    td = env.reset()
    policy.reset(n, seed)
    done = torch.zeros(n, dtype=torch.bool)
    returns = torch.zeros(n, dtype=torch.float64)
    success = torch.zeros(n, dtype=torch.bool)
    unstable = torch.zeros(n, dtype=torch.bool)
    lengths = torch.zeros(n, dtype=torch.int64)
    obs_log, act_log, ep_log = [], [], []
    steps = 0
    velocity, change, changes = None, 0.0, 0
    while not done.all():
        td = policy(td)
        now = td["action"].reshape(n, -1)[:, ACTION_VELOCITY].double()
        if velocity is not None:  # a live rollout was live at the step before too
            change += float((now - velocity).abs()[~done].sum())
            changes += int((~done).sum()) * len(ACTION_VELOCITY)
        velocity = now
        if keep_samples:
            live = torch.nonzero(~done).squeeze(1)
            obs_log.append(td["observation"].reshape(n, -1)[live])
            act_log.append(td["action"].reshape(n, -1)[live])
            ep_log.append(live)
        out = env.step(td)["next"]
        live = ~done
        returns += torch.where(live, out["reward"].reshape(n).double(), 0.0)
        lengths += live
        success |= out["success"].reshape(n) & live
        unstable |= out["unstable"].reshape(n) & live
        steps += int(live.sum())
        done |= out["done"].reshape(n)
        td = out
        if on_step is not None:
            on_step(steps)
    after = env.counters()
    res = {
        "return_mean": float(returns.mean()),
        "return_se": mean_se(returns.tolist())[1],  # NaN for one rollout (null in results.json)
        "success_rate": float(success.double().mean()),
        "env_steps": int(steps),
        "wall_s": time.perf_counter() - t0,
        "unstable_episodes": int(unstable.sum()),
        "invalid_rotations": int(after["invalid_rotations"] - before["invalid_rotations"]),
        "singular_steps": int(after["singular_steps"] - before["singular_steps"]),
        "action_change": change / changes if changes else 0.0,
        "returns": returns.tolist(),
        "lengths": lengths.tolist(),
        "successes": success.tolist(),
    }
    if keep_samples:
        res["samples"] = {"observation": torch.cat(obs_log).numpy(),
                          "action": torch.cat(act_log).numpy(), "rollout": torch.cat(ep_log).numpy()}
    return res


def action_change(actions: np.ndarray, episode: np.ndarray) -> float:
    """Mean |v_t - v_(t-1)| (m/s, per velocity coordinate) of the commanded velocities over
    consecutive steps of the same episode (rows in time order within each episode): what
    `run_evaluation` reports of a policy's rollouts, here of any set of episodes (the demos)."""
    from bimanual.task import ACTION_VELOCITY

    actions, episode = np.asarray(actions), np.asarray(episode)
    same = episode[1:] == episode[:-1]
    steps = np.abs(np.diff(actions[:, ACTION_VELOCITY].astype(np.float64), axis=0))[same]
    return float(steps.mean()) if len(steps) else 0.0


class PolicyAdapter:
    """Any `reset(n)` / `act(observation) -> action` policy as the module `run_evaluation`
    steps: observations to numpy, its actions checked (shape, finite) and back to tensors."""

    def __init__(self, policy, obs_dim: int, act_dim: int):
        for name in ("reset", "act"):
            if not callable(getattr(policy, name, None)):
                raise TypeError(f"a policy needs reset(n) and act(observation) -> action; "
                                f"{type(policy).__name__} has no {name}()")
        self.policy, self.obs_dim, self.act_dim = policy, obs_dim, act_dim
        params = inspect.signature(policy.reset).parameters
        self.takes_seeds = "seeds" in params or len(params) >= 2

    def reset(self, n: int, seeds=None) -> None:
        if self.takes_seeds:
            self.policy.reset(n, seeds=list(seeds) if seeds is not None else None)
        else:
            self.policy.reset(n)

    def __call__(self, td):
        obs = td["observation"].reshape(-1, self.obs_dim).numpy()
        action = np.asarray(self.policy.act(obs), dtype=np.float32)
        if action.shape != (len(obs), self.act_dim):
            raise ValueError(f"the policy's act() returned shape {action.shape}; the task needs "
                             f"({len(obs)}, {self.act_dim}) for {len(obs)} observations")
        return td.set("action", torch.from_numpy(action).reshape(*td.batch_size, self.act_dim))


def protocol_record(env_cfg, root: str | Path | None = None) -> dict:
    """The set of original demos the protocol starts from at a level: the training split of
    the benchmark's expert dataset, by seed, from its metadata (the local dataset's under
    `root`, else the committed expert record under `results/expert`)."""
    from bimanual.config import REPO_DIR
    from bimanual.demos import config_fingerprint

    rel = Path(env_cfg.scene.variant) / env_cfg.name / "train" / "meta.json"
    places = ([Path(root) / rel] if root is not None else []) + [REPO_DIR / "results" / "expert" / rel]
    meta_path = next((p for p in places if p.is_file()), None)
    if meta_path is None:
        raise ValueError(f"no expert dataset metadata for {env_cfg.name} ({env_cfg.scene.variant}) "
                         f"at {' or '.join(map(str, places))}: the protocol's starts come from it")
    meta = json.loads(meta_path.read_text())
    fingerprint = config_fingerprint(env_cfg)
    if meta.get("demo_fingerprint") != fingerprint:
        raise ValueError(f"{meta_path} was made for another task configuration (demo fingerprint "
                         f"{meta.get('demo_fingerprint')}, this one {fingerprint})")
    from bimanual.dataset import identity_checksum

    return {"split": "train", "demo_fingerprint": fingerprint, "regenerable": not meta.get("imported"),
            "demo_seeds": [int(s) for s in meta["demo_seeds"]], "checksums": None,
            "meta": str(meta_path), "identity": identity_checksum(meta)}


def evaluate(policy, env: str = "zero_noise", *, seed: int = 0, rollouts: int = 10,
             eval_index: int = 0, scene: str = "reference", horizon: str | int = "eval",
             workers: int = 1, originals: str | Path = "data/original",
             datasets: str | Path | None = "data/datasets") -> dict:
    """Score `policy` under the protocol: `rollouts` rollouts of evaluation `eval_index` of
    `seed` at level `env` (the paper's: 10 rollouts of the 2400-step horizon). Returns the
    evaluation (return_mean, return_se, success_rate, per-rollout returns, lengths, successes,
    ...) with where its starts came from (`starts`)."""
    from bimanual import make_env, starts
    from bimanual.config import load_env_config
    from bimanual.task import ACT_DIM, OBS_DIM

    if int(rollouts) < 1 or int(seed) < 0 or int(eval_index) < 0:
        raise ValueError(f"rollouts={rollouts} must be >= 1, seed={seed} and eval_index="
                         f"{eval_index} >= 0")
    env_cfg = load_env_config(env, scene=scene)
    record = protocol_record(env_cfg, datasets)
    begin = starts.from_record(record, originals, env_cfg, int(seed), int(eval_index), int(rollouts))
    adapter = PolicyAdapter(policy, OBS_DIM, ACT_DIM)
    batched = make_env(env_cfg, num_envs=int(rollouts), horizon=horizon, demos=begin.demos,
                       progress=False, workers=int(workers))
    try:
        result = scheduled_evaluation(batched, adapter, int(seed), int(eval_index),
                                      keep_samples=False)
    finally:
        batched.close()
    steps = {"eval": env_cfg.task.eval_horizon, "train": env_cfg.task.train_horizon}.get(horizon, horizon)
    result.update(eval_index=int(eval_index), starts=begin.source, starts_of=record["meta"],
                  env=env_cfg.name, scene=env_cfg.scene.variant, seed=int(seed), horizon=int(steps))
    return result
