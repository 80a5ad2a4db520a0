"""The evaluation protocol: rollouts of one evaluation stepped as a batch.

All rollouts of an evaluation live in one batched env (batch [rollouts]); the policy is called
once per step for all of them. A rollout that ends stays done (the env holds it) until the
last one ends. A diverged rollout ends with the env's charge for its remaining steps (see
`bimanual.env`), so divergence can never beat surviving.
"""
from __future__ import annotations

import time

import numpy as np
import torch

from bimanual.stats import json_number, mean_se


def evaluation_steps(total: int, num_evals: int) -> list[int]:
    """`num_evals` evenly spaced training steps in (0, total] (the authors' reference
    implementation's schedule)."""
    if num_evals < 1:
        raise ValueError(f"eval.num_evals must be >= 1, got {num_evals}")
    pts = sorted({max(1, int(round(x))) for x in np.linspace(0, total, num_evals + 1)[1:]})
    return pts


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
    horizon), invalid 6-D rotations in the policy's actions and singular OSC steps.
    `on_step(steps_so_far)` is called after every batched step (progress display)."""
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
    while not done.all():
        td = policy(td)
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
        "returns": returns.tolist(),
        "lengths": lengths.tolist(),
        "successes": success.tolist(),
    }
    if keep_samples:
        res["samples"] = {"observation": torch.cat(obs_log).numpy(),
                          "action": torch.cat(act_log).numpy(), "rollout": torch.cat(ep_log).numpy()}
    return res


EVAL_KEYS = ("step", "return_mean", "return_se", "success_rate", "env_steps", "wall_s",
             "train_wall_s", "unstable_episodes", "invalid_rotations", "singular_steps",
             "training", "validation", "device", "mode", "other_mode", "collection")
OTHER_MODE_KEYS = ("return_mean", "return_se", "success_rate", "returns", "lengths", "successes",
                   "wall_s")
# the true outcome of a training collection's episodes, logged by GAIL and DAgger every iteration
TRUTH_KEYS = ("collect/true_return_mean", "collect/true_length_mean", "collect/true_success_rate")


def collection_truth(batch) -> dict:
    """The true env outcome of a training collection (rollouts, T): each row's first episode
    (a row starts at a reset; an episode that ends early is followed by another, cut off by
    the batch), before any learned reward replaces the env's: mean return, mean length and
    success rate over the rows."""
    done = batch["next", "done"].reshape(batch.shape).bool()
    reward = batch["next", "reward"].reshape(batch.shape).double()
    rows, steps = batch.shape
    # an env without the task's success flag (a synthetic one, gpu_check's) counts none
    success = batch.get(("next", "success"), torch.zeros(rows, steps, 1, dtype=torch.bool))
    success = success.reshape(batch.shape).bool()
    ended = done.any(-1)
    first = torch.where(ended, done.int().argmax(-1), torch.full_like(ended, steps - 1, dtype=torch.long))
    within = torch.arange(steps)[None] <= first[:, None]
    return {TRUTH_KEYS[0]: float((reward * within).sum(-1).mean()),
            TRUTH_KEYS[1]: float((first + 1).double().mean()),
            TRUTH_KEYS[2]: float((success[torch.arange(rows), first] & ended).double().mean())}


def other_mode_record(mode: str, evaluation: dict) -> dict:
    """What an evaluation keeps of the same rollouts acted in the policy's other mode."""
    out = {"mode": mode, **{k: evaluation[k] for k in OTHER_MODE_KEYS}}
    out["return_se"] = json_number(out["return_se"])
    return out
ROLLOUT_KEYS = ("eval_index", "returns", "lengths", "successes")  # per rollout, for the best


def describe(evaluation: dict, per_rollout: bool = False) -> dict:
    """The evaluation's record for results.json: JSON-valid, so `return_se` (NaN for a single
    rollout: no spread can be estimated) is written as null."""
    keys = EVAL_KEYS + (ROLLOUT_KEYS if per_rollout else ())
    out = {k: evaluation[k] for k in keys if k in evaluation}  # a re-evaluation has no training
    if "return_se" in out:
        out["return_se"] = json_number(out["return_se"])
    return out
