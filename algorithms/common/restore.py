"""A trained policy back from its run directory, with no training data and no pickle:
`policy/` (the policy of the best evaluation, the number every table reports: a safetensors
file and its config, `algorithms.common.policy_file`) or the acting part of `checkpoint.pt`
(the last one, read with `weights_only=True`). Re-evaluation, videos and analyses all come
through here, and say why a result made elsewhere may differ.
"""
from __future__ import annotations

import sys
from pathlib import Path

import torch

from algorithms.common import checkpoint, policy_file
from algorithms.common.numerics import configure, device_difference, resolve_device
from algorithms.common.run_settings import ConfigError, check_run_folder, read_run_config
from bimanual import provenance
from bimanual.config import validate_env_config


def stored_evaluation(run_dir: Path, ckpt: str) -> dict:
    """The evaluation a run's `ckpt` policy scored (with the code that made it), from the
    policy's config.json (best) or the checkpoint (last)."""
    _, ckpt_path = check_run_folder(run_dir, ckpt)
    try:
        if ckpt == "best":
            config = policy_file.read_config(ckpt_path)
            return {**config["evaluation"], "code": config.get("code")}
        state = checkpoint.load(ckpt_path)
        return {**state["evaluations"][-1], "code": state.get("code")}
    except checkpoint.CheckpointError as err:  # already names the file and the fix
        raise ConfigError(str(err)) from None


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
    """The one way to get a trained policy back (evaluation, videos, analyses).
    Returns (algorithm, run config, the training env config, stored evaluation)."""
    cfg_path, ckpt_path = check_run_folder(run_dir, ckpt)
    run_cfg = read_run_config(cfg_path)
    stored = stored_evaluation(run_dir, ckpt)
    dev = resolve_device(run_device(stored) if device in (None, "None") else device)
    if dev.type == "cpu":
        torch.set_num_threads(int(run_cfg.threads))
    precision = str(run_cfg.get("precision", "32"))
    configure(dev, precision)
    train_env_cfg = validate_env_config(run_cfg.env)
    try:
        if ckpt == "best":
            algo, config = policy_file.load_policy(ckpt_path, dev, precision)
            if config["algorithm"] != run_cfg.algo.name:
                raise ConfigError(f"{ckpt_path} holds a {config['algorithm']!r} policy but "
                                  f"{cfg_path} trains {run_cfg.algo.name!r}")
        else:
            from bimanual.task import ACT_DIM, OBS_DIM

            algo = policy_file.build_acting(
                run_cfg.algo, OBS_DIM, ACT_DIM, dev, seed=int(run_cfg.seed),
                train_horizon=int(run_cfg.eval.train_horizon),
                policy_block=int(run_cfg.eval.get("policy_block", 10)), precision=precision)
            policy_file.load_acting(algo, checkpoint.load(ckpt_path)["algo"], ckpt_path)
    except checkpoint.CheckpointError as err:
        raise ConfigError(str(err)) from None
    return algo, run_cfg, train_env_cfg, stored


def compare(evaluation: dict, stored: dict, rollouts: int, starts, code: dict,
            computed_on: dict) -> dict:
    """An evaluation made again against the stored one, rollout for rollout: how many are
    bit-identical (return and length), by how much the others differ, and the cause of a
    difference: starts that are not the run's (data of another identity, or regenerated with
    other kernels), another device, code or CPU numerics."""
    returns, lengths = stored.get("returns") or [], stored.get("lengths") or []
    kept = min(rollouts, len(returns))
    differing = [i for i in range(kept) if evaluation["returns"][i] != returns[i]
                 or evaluation["lengths"][i] != lengths[i]]
    out = {"compared_rollouts": kept, "reproduces_stored": not differing,
           "differing_rollouts": differing, "starts": starts.source,
           "starts_checked": starts.checked, "differing_starts": list(starts.differing)}
    same = kept - len(differing)
    if not differing:
        out["verdict"] = (f"bit-identical: all {kept} of the stored evaluation's rollouts "
                          f"(starts: {starts.source})")
        return out
    largest = max(abs(evaluation["returns"][i] - returns[i]) for i in differing)
    out["largest_return_difference"] = largest
    if starts.differing:
        causes = [f"the starts of rollouts {starts.differing} are not the run's ({starts.source}): "
                  f"the data differs, so the rollouts must"]
    elif not starts.checked:
        causes = [f"the run recorded no checksums of its evaluation starts, so they come from "
                  f"{starts.source}"]
    else:
        causes = why_not(stored, code, computed_on)
    out["why_not"] = causes
    out["verdict"] = (f"bit-identical: {same} of {kept}, the rest within {largest:.3g}; "
                      + "; ".join(causes))
    return out
