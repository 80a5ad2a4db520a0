"""A trained policy as data: `model.safetensors` + `config.json` in a folder of its own.

The convention of LeRobot and the Hugging Face libraries. `model.safetensors` holds every
tensor the acting policy reads, the networks' weights and the normalisers' statistics, named
`<module>.<tensor>` (e.g. `obs_norm.lo`, `net.body.0.weight`); safetensors is a header of
names, shapes and dtypes followed by raw numbers, so reading one runs no code. `config.json`
holds everything else needed to act (the algorithm, its typed settings: network sizes,
chunking, acting mode; the observation and action sizes) and what the policy scored (the
evaluation that made it the run's best, the code that trained it), plus the tensors' sha256.

A policy is rebuilt without its training data: the algorithm is built on a stand-in dataset
of the right sizes (`acting_only_dataset`) and every tensor it acts with is then loaded, so
the statistics fitted on the real data come back from the file, not from the data.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import torch

from algorithms.common.checkpoint import CheckpointError

FORMAT = "bimanual-policy"
FORMAT_VERSION = 1
WEIGHTS, CONFIG = "model.safetensors", "config.json"
FOLDER = "policy"  # a run's best policy: <run>/policy/


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def to_layout(obj, name: str, tensors: dict) -> dict:
    """The structure of an acting state as JSON, each tensor replaced by its name in
    `tensors` (filled here): `{"tensor": name}`, `{"dict": {...}}`, `{"list": [...]}` or
    `{"value": a number, string, bool or null}` (an EMA's decay, a step count)."""
    if isinstance(obj, torch.Tensor):
        if name in tensors:  # keys with dots could spell one name twice
            raise CheckpointError(f"the acting state names two tensors {name!r}")
        tensors[name] = obj.detach().cpu().contiguous()
        return {"tensor": name}
    if isinstance(obj, dict):
        if not all(isinstance(k, str) for k in obj):
            raise CheckpointError(f"the acting state's {name} has keys that are not strings")
        return {"dict": {k: to_layout(v, f"{name}.{k}" if name else k, tensors) for k, v in obj.items()}}
    if isinstance(obj, (list, tuple)):
        return {"list": [to_layout(v, f"{name}.{i}", tensors) for i, v in enumerate(obj)]}
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return {"value": obj}
    raise CheckpointError(f"the acting state's {name} is a {type(obj).__name__}: a policy file "
                          f"holds tensors, numbers, strings, lists and dicts only")


def from_layout(layout, tensors: dict, used: set, where: str = "layout"):
    """`to_layout`'s inverse; every name it meets must be one of `tensors`."""
    if not isinstance(layout, dict) or len(layout) != 1:
        raise CheckpointError(f"the policy's {where} is not a layout entry")
    (kind, body), = layout.items()
    if kind == "tensor":
        if body not in tensors:
            raise CheckpointError(f"the policy's layout names a tensor {body!r} that "
                                  f"{WEIGHTS} does not hold")
        used.add(body)
        return tensors[body]
    if kind == "dict" and isinstance(body, dict):
        return {k: from_layout(v, tensors, used, f"{where}.{k}") for k, v in body.items()}
    if kind == "list" and isinstance(body, list):
        return [from_layout(v, tensors, used, f"{where}.{i}") for i, v in enumerate(body)]
    if kind == "value" and (body is None or isinstance(body, (bool, int, float, str))):
        return body
    raise CheckpointError(f"the policy's {where} holds an unknown entry {kind!r}")


def save_policy(folder: Path, algo, evaluation: dict, code: list) -> None:
    """Write `algo`'s acting policy with the evaluation it scored to `folder` (replaced as a
    whole, atomically: a reader sees the old policy or the new one)."""
    import dataclasses

    from safetensors.torch import save_file

    from bimanual.files import atomic_dir

    tensors: dict = {}
    layout = to_layout(algo.acting_state_dict(), "", tensors)
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(folder, replace=True) as tmp:
        save_file(tensors, str(tmp / WEIGHTS), metadata={"format": FORMAT})
        config = {
            "format": FORMAT, "format_version": FORMAT_VERSION, "algorithm": algo.name,
            "algo": dataclasses.asdict(algo.cfg), "obs_dim": int(algo.ctx.obs_dim),
            "act_dim": int(algo.ctx.act_dim), "train_horizon": int(algo.ctx.train_horizon),
            "policy_block": int(algo.ctx.policy_block), "seed": int(algo.ctx.seed), "step": algo.step,
            "action_modes": list(algo.action_modes()),
            "weights": {"file": WEIGHTS, "sha256": sha256(tmp / WEIGHTS), "tensors": len(tensors)},
            "layout": layout,  # where each tensor of model.safetensors goes
            "evaluation": evaluation, "code": list(code),
        }
        (tmp / CONFIG).write_text(json.dumps(config, indent=1))


def is_policy_folder(folder: Path) -> bool:
    return (Path(folder) / CONFIG).is_file() and (Path(folder) / WEIGHTS).is_file()


def read_config(folder: Path) -> dict:
    """A policy folder's config.json, checked: one CheckpointError naming the file otherwise."""
    path = Path(folder) / CONFIG
    try:
        config = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{path} cannot be read ({' '.join(str(err).split())[:200]}); "
                              f"use a policy folder this project wrote") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a {FORMAT} config (no \"format\": \"{FORMAT}\")")
    if int(config.get("format_version", 0)) > FORMAT_VERSION:
        raise CheckpointError(f"{path} has format_version {config['format_version']}; this code "
                              f"reads up to {FORMAT_VERSION}: update the project")
    missing = [k for k in ("algorithm", "algo", "obs_dim", "act_dim", "step", "weights", "layout")
               if k not in config]
    if missing:
        raise CheckpointError(f"{path} lacks {missing}; use a policy folder this project wrote")
    return config


def read_tensors(folder: Path, config: dict) -> dict[str, torch.Tensor]:
    """The policy's tensors, after checking that the file is the one its config names."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    path = Path(folder) / WEIGHTS
    want = config["weights"].get("sha256")
    if not path.is_file():
        raise CheckpointError(f"{path} does not exist; a policy folder holds {WEIGHTS} and {CONFIG}")
    if want and sha256(path) != want:
        raise CheckpointError(f"{path} is not the file its {CONFIG} was written with (sha256 "
                              f"differs): the folder was changed or damaged; use the policy as "
                              f"it was written")
    try:
        return load_file(str(path), device="cpu")
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"{path} cannot be read ({' '.join(str(err).split())[:200]})") from None


class _ActingOnlyData:
    """A stand-in for the expert dataset: an algorithm builds its networks and normalisers on
    it, and the policy file then replaces every tensor it acts with."""

    def __init__(self, obs_dim: int, act_dim: int, episodes: int = 2, length: int = 64):
        rows = episodes * length
        gen = torch.Generator().manual_seed(0)
        self.data = {
            "observation": torch.rand(rows, obs_dim, generator=gen),
            "action": torch.rand(rows, act_dim, generator=gen),
            "episode": torch.arange(episodes).repeat_interleave(length),
        }
        self.meta: dict = {}
        self.folder = None


def acting_only_dataset(obs_dim: int, act_dim: int) -> _ActingOnlyData:
    return _ActingOnlyData(obs_dim, act_dim)


def build_acting(algo_cfg, obs_dim: int, act_dim: int, device, seed: int = 0,
                 train_horizon: int = 1600, policy_block: int = 10, precision: str = "32"):
    """The algorithm of `algo_cfg`, built for acting only (no training data, no envs)."""
    from algorithms.common import base

    ctx = base.Context(dataset=acting_only_dataset(obs_dim, act_dim), obs_dim=obs_dim,
                       act_dim=act_dim, seed=seed, device=device, precision=precision,
                       train_horizon=train_horizon, policy_block=policy_block)
    return base.build(algo_cfg, ctx)


def load_acting(algo, acting: dict, source: Path) -> None:
    """Load an acting state into `algo`, or a CheckpointError saying what does not fit."""
    try:
        algo.load_acting_state_dict(acting)
    except (RuntimeError, KeyError, ValueError) as err:
        why = " ".join(str(err).split())[:300]
        raise CheckpointError(f"{source} does not fit the {algo.name} policy its settings build "
                              f"({why})") from None


def load_policy(folder: Path, device: torch.device, precision: str = "32"):
    """(algorithm ready to act, config.json) from a policy folder; no pickle is read."""
    folder = Path(folder)
    config = read_config(folder)
    tensors = read_tensors(folder, config)
    try:
        algo = build_acting(config["algo"], int(config["obs_dim"]), int(config["act_dim"]), device,
                            seed=int(config.get("seed", 0)),
                            train_horizon=int(config.get("train_horizon", 1600)),
                            policy_block=int(config.get("policy_block", 10)), precision=precision)
    except ValueError as err:  # AlgoConfigError: settings this code cannot build
        raise CheckpointError(f"{folder / CONFIG}: {err}") from None
    if algo.name != config["algorithm"]:
        raise CheckpointError(f"{folder / CONFIG} names algorithm {config['algorithm']!r} but its "
                              f"settings build {algo.name!r}")
    used: set = set()
    acting = from_layout(config["layout"], tensors, used)
    if set(tensors) - used:
        raise CheckpointError(f"{folder / WEIGHTS} holds tensors its config does not place: "
                              f"{sorted(set(tensors) - used)[:3]}")
    load_acting(algo, acting, folder)
    return algo, config


def convert_legacy(run_dir: Path, run_cfg=None) -> bool:
    """A run folder's `best.pt` (the pickle-based format before policy folders), read as data
    only (`weights_only=True`), rewritten as `policy/` and removed. False: nothing to convert."""
    from omegaconf import OmegaConf

    from algorithms.common import checkpoint

    run_dir = Path(run_dir)
    legacy = run_dir / "best.pt"
    if not legacy.exists():
        return False
    state = checkpoint.load(legacy)
    if not isinstance(state, dict) or not {"acting", "evaluation"} <= set(state):
        raise CheckpointError(f"{legacy} is not a best-policy file of this project (no acting "
                              f"state or evaluation)")
    run_cfg = run_cfg if run_cfg is not None else OmegaConf.load(run_dir / "config.yaml")
    from bimanual.task import ACT_DIM, OBS_DIM  # every run of the task has these sizes

    algo = build_acting(run_cfg.algo, OBS_DIM, ACT_DIM, torch.device("cpu"), seed=int(run_cfg.seed),
                        train_horizon=int(run_cfg.eval.train_horizon),
                        policy_block=int(run_cfg.eval.get("policy_block", 10)))
    if state.get("algorithm") not in (None, algo.name):
        raise CheckpointError(f"{legacy} holds a {state['algorithm']!r} policy but "
                              f"{run_dir / 'config.yaml'} trains {algo.name!r}")
    load_acting(algo, state["acting"], legacy)
    from algorithms.common.evaluation import describe

    save_policy(run_dir / FOLDER, algo, describe(state["evaluation"], per_rollout=True),
                state.get("code") or [])
    os.unlink(legacy)
    return True

