"""A trained policy back from its run directory: the algorithm rebuilt from the run's own
`config.yaml`, the checkpoint's acting state loaded (`best.pt`: the policy of the best
evaluation, the number every table reports; `checkpoint.pt`: the last one). Re-evaluation,
videos and analyses all come through here, and say why a result made elsewhere may differ.
"""
from __future__ import annotations

import sys
from pathlib import Path

import torch
from omegaconf import OmegaConf

from algorithms.common import base, checkpoint
from algorithms.common.numerics import configure, device_difference, resolve_device
from algorithms.common.run_data import load_expert_data
from algorithms.common.run_settings import ConfigError, check_run_folder
from algorithms.config import typed_config
from bimanual import provenance
from bimanual.config import validate_env_config


def load_run(run_dir: Path, ckpt: str):
    """(run config, checkpoint path, acting state, stored evaluation) or a ConfigError naming
    the file."""
    cfg_path, ckpt_path = check_run_folder(run_dir, ckpt)
    run_cfg = OmegaConf.load(cfg_path)
    try:
        state = checkpoint.load(ckpt_path)
    except checkpoint.CheckpointError as err:  # already names the file and the fix
        raise ConfigError(str(err)) from None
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
    algo = base.build(typed_config(run_cfg.algo), ctx)
    try:
        algo.load_acting_state_dict(acting)
    except (RuntimeError, KeyError, ValueError) as err:
        raise ConfigError(f"{ckpt_path} does not fit the {algo.name} policy that {run_dir}/config.yaml "
                          f"builds (another algorithm or code version?): {err}") from err
    return algo, run_cfg, train_env_cfg, dataset, stored
