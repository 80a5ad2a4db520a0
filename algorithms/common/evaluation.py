"""What a training run makes of the evaluation protocol: when it evaluates, what each
evaluation's record keeps (and of its other acting mode), and the true outcome of training
collections. The rollouts themselves are the benchmark's (`bimanual.benchmark`), the same
for this project's algorithms and for any other policy.
"""
from __future__ import annotations

import numpy as np
import torch

# the protocol's rollouts themselves belong to the benchmark (any policy is scored by them)
from bimanual.benchmark import action_change, run_evaluation, scheduled_evaluation  # noqa: F401
from bimanual.stats import json_number


def evaluation_steps(total: int, num_evals: int) -> list[int]:
    """`num_evals` evenly spaced training steps in (0, total] (the authors' reference
    implementation's schedule)."""
    if num_evals < 1:
        raise ValueError(f"eval.num_evals must be >= 1, got {num_evals}")
    pts = sorted({max(1, int(round(x))) for x in np.linspace(0, total, num_evals + 1)[1:]})
    return pts


EVAL_KEYS = ("step", "return_mean", "return_se", "success_rate", "env_steps", "wall_s",
             "train_wall_s", "unstable_episodes", "invalid_rotations", "singular_steps",
             "action_change", "training", "validation", "device", "mode", "other_mode", "collection")
OTHER_MODE_KEYS = ("return_mean", "return_se", "success_rate", "returns", "lengths", "successes",
                   "action_change", "wall_s")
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
