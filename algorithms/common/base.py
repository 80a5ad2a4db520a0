"""The surface every algorithm exposes to `train.py`, and what it is given.

`train.py` owns the schedule (when to evaluate), evaluation, checkpoints and logging; an
algorithm only knows how to train for a budget, hand out its acting policy (one TensorDict
module, used by evaluation and by every collector) and save or restore its whole state
(networks, optimisers, random generators, replay buffers).

Each algorithm's typed config (the schema of its settings, with no values) lives apart, in
`algorithms.config.<name>`, which imports no torch: a command line is checked before this
module loads.
"""
from __future__ import annotations

import contextlib
import dataclasses
import importlib
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import torch

from algorithms.config import AlgoConfig, AlgoConfigError, config_class, typed_config


def _no_progress(step: float) -> None:
    pass


@dataclass
class Context:
    """What an algorithm is given; it asks for exactly what it needs.

    obs_dim / act_dim come from the env's specs (never spelled as literals in algorithms);
    `env_factory(num_envs, expert_labels)` returns a picklable zero-argument factory of a
    batched training env (training horizon `train_horizon`, the training demos' starts), for
    collectors in other processes; `make_env(...)` builds one here. `device` holds the
    networks (the simulation stays on CPU)."""

    dataset: Any  # bimanual.dataset.ExpertDataset (or anything with `.data`)
    obs_dim: int
    act_dim: int
    seed: int
    log: Callable[[dict, int], None] = lambda metrics, step: None  # noqa: E731
    progress: Callable[[float], None] = _no_progress  # training reached this step (fractional ok)
    env_factory: Callable[..., Callable[[], Any]] | None = None  # (num_envs, expert_labels)
    train_horizon: int = 1600
    device: torch.device = dataclasses.field(default_factory=lambda: torch.device("cpu"))
    precision: str = "32"  # 32 | bf16 (autocast in training where the algorithm allows it)
    policy_block: int = 10  # rollouts per network call while acting (`policy.in_blocks`)

    def make_env(self, num_envs: int, expert_labels: bool = False):
        """A batched training env in this process."""
        if self.env_factory is None:
            raise RuntimeError("this algorithm needs training envs, but the Context has no env_factory")
        return self.env_factory(num_envs, expert_labels)()

    def torch_generator(self, purpose, *index) -> torch.Generator:
        """A CPU torch generator on the run's stream for `purpose` (`bimanual.seeding`).
        Random tensors are drawn on the CPU and moved, so a run is the same on any device."""
        from bimanual import seeding

        return seeding.torch_generator(self.seed, purpose, *index)

    def torch_seed(self, purpose, *index) -> int:
        from bimanual import seeding

        return seeding.torch_seed(self.seed, purpose, *index)

    def seed_stream(self, purpose, *index) -> np.random.SeedSequence:
        from bimanual import seeding

        return seeding.stream(self.seed, purpose, *index)

    def autocast(self):
        if self.precision == "bf16":
            return torch.autocast(self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()


def check_one_mode(algo: "Algorithm", mode: str | None) -> None:
    """For a policy that acts one way only: no mode may be asked for."""
    if mode is not None:
        raise ValueError(f"{algo.name} acts one way only; it has no acting mode {mode!r}")


class _LearnsFromDemos:
    """`Algorithm.learns_from_demos`, read from the class's `Config`: its one home."""

    def __get__(self, obj, owner) -> bool:
        return owner.Config.learns_from_demos


class Algorithm:
    name = "base"
    Config: type[AlgoConfig] = AlgoConfig
    unit = "steps"      # the unit of `total_steps` (iterations, rounds, epochs)
    learns_from_demos = _LearnsFromDemos()  # False: an oracle teaches it (DAgger)
    total_steps: int

    def __init__(self, cfg: AlgoConfig, ctx: Context):
        self.cfg = cfg
        self.ctx = ctx
        self.device = ctx.device
        self.step = 0

    def train_until(self, step: int) -> None:
        """Advance training to `step` (<= total_steps)."""
        raise NotImplementedError

    def acting_policy(self, mode: str | None = None):
        """The acting policy: a `TensorDictModuleBase` that reads `observation` and writes
        `action` and has `reset(n, seeds)`: n rollouts, each with its own seed, so rollout i
        draws the same numbers whatever n is (see `algorithms.common.policy.ActingPolicy`).
        `mode`: one of `action_modes()` (None: the protocol's, the first)."""
        raise NotImplementedError

    def action_modes(self) -> tuple[str, ...]:
        """How the policy can act, the protocol's way first: ("mean", "sample") or ("sample",
        "mean") for a Gaussian policy (its `deterministic_eval` picks); () for a policy that
        acts one way only. Evaluations measure the second mode beside the first
        (`eval.other_mode`), so a policy that has learned but not converged shows."""
        return ()

    def heldout(self, data, rows: torch.Tensor, streams, generator: torch.Generator) -> dict:
        """On held-out expert transitions `data[rows]` (`algorithms.common.validation`):
        {"loss": its own loss there, "baseline_loss": that loss for the mean-action predictor,
        "pred": the actions its acting policy would execute, "target": the expert's for them,
        and its learning diagnostics}. Stochastic acting draws from `streams` (one per row),
        anything else random from `generator`: never from the training streams."""
        raise NotImplementedError

    def state_dict(self) -> dict:
        raise NotImplementedError

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError

    def acting_modules(self) -> dict:
        """name -> module: everything the acting policy reads (weights, normalisers), no
        optimiser or buffer state. `policy/` (`policy_file`) and `evaluate.py` go through these."""
        raise NotImplementedError

    def acting_state_dict(self) -> dict:
        return {"step": self.step, **{k: m.state_dict() for k, m in self.acting_modules().items()}}

    def load_acting_state_dict(self, state: dict) -> None:
        self.step = state["step"]
        for k, m in self.acting_modules().items():
            m.load_state_dict(state[k])

    def close(self) -> None:
        """Release what training holds (collector processes); called once at the end."""


REGISTRY: dict[str, type[Algorithm]] = {}


def register(cls: type[Algorithm]) -> type[Algorithm]:
    """Class decorator: `cls` is algorithm `cls.name`; its `Config` is the schema of that name
    in `algorithms/config/<name>.py`."""
    schema = config_class(cls.name)
    if cls.Config is not schema:
        raise TypeError(f"{cls.__name__}.Config is {cls.Config.__name__}, but the schema of "
                        f"{cls.name!r} (algorithms/config/{cls.name}.py) is {schema.__name__}")
    REGISTRY[cls.name] = cls
    return cls


def algorithm_class(name: str) -> type[Algorithm]:
    if name not in REGISTRY:
        try:
            importlib.import_module(f"algorithms.{name}")
        except ModuleNotFoundError:
            pass
    if name not in REGISTRY:
        raise AlgoConfigError(f"unknown algorithm {name!r}; available: {', '.join(registered())}")
    return REGISTRY[name]


NOT_ALGORITHMS = {"common", "config", "bench", "collection_bench", "gpu_check"}  # modules of the package that register none


def registered() -> list[str]:
    """Every algorithm the package defines (its modules imported first: a fresh process has
    registered only those it has used)."""
    import pkgutil

    import algorithms

    for mod in pkgutil.iter_modules(algorithms.__path__):
        if mod.name not in NOT_ALGORITHMS:
            importlib.import_module(f"algorithms.{mod.name}")
    return sorted(REGISTRY)


def build(cfg, ctx: Context) -> Algorithm:
    typed = cfg if isinstance(cfg, AlgoConfig) else typed_config(cfg)
    return algorithm_class(typed.name)(typed, ctx)
