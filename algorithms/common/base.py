"""The surface every algorithm exposes to `train.py`, and what it is given.

`train.py` owns the schedule (when to evaluate), evaluation, checkpoints and logging; an
algorithm only knows how to train for a budget, hand out its acting policy (one TensorDict
module, used by evaluation and by every collector) and save or restore its whole state
(networks, optimisers, random generators, replay buffers).

Each algorithm owns a typed config: a dataclass that is the schema (each field's type, a
one-line description, and `validate()`), with no values of its own. The values live in one
place each: hyperparameters (the paper's best, as released with the authors' reference
implementation) in `conf/train/algo/<name>.yaml`, training lengths in
`conf/train/budget/<budget>/<name>.yaml`. An unknown key, a missing value or an impossible
one fails before anything runs, naming the key and the fix.
"""
from __future__ import annotations

import contextlib
import dataclasses
import difflib
import importlib
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import torch
from omegaconf import MISSING, OmegaConf
from omegaconf.errors import OmegaConfBaseException


class AlgoConfigError(ValueError):
    """An algorithm setting that cannot work; raised before any training."""


def setting(description: str, length: bool = False):
    """A field of an algorithm's config schema: its type comes from the annotation, its value
    from `conf/train/algo/<name>.yaml` (or, for `length=True` fields, the training length,
    from `conf/train/budget/<budget>/<name>.yaml`); a value missing there is an error."""
    return dataclasses.field(default=MISSING, metadata={"description": description,
                                                        "length": length})


@dataclass
class AlgoConfig:
    """Base of the algorithms' config schemas; `name` selects the algorithm."""

    name: str = setting("the algorithm: a registered name (its module in algorithms/)")

    def validate(self) -> None:
        """Raise `AlgoConfigError` naming the key and the fix; subclasses extend it."""

    # helpers for subclasses' validate()
    def need_positive(self, *keys: str) -> None:
        for k in keys:
            v = getattr(self, k)
            values = v if isinstance(v, (list, tuple)) else [v]
            if v is None or any(x is None or not x > 0 for x in values):
                raise AlgoConfigError(f"algo.{k}={v} is impossible: it must be > 0 "
                                      f"(e.g. algo.{k}=<a positive value>)")

    def need_range(self, key: str, lo: float, hi: float, lo_open=False, hi_open=False) -> None:
        v = getattr(self, key)
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
        if not ok:
            lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
            raise AlgoConfigError(f"algo.{key}={v} must lie in {lb}{lo}, {hi}{rb}")

    def need_choice(self, key: str, choices) -> None:
        if getattr(self, key) not in choices:
            raise AlgoConfigError(f"algo.{key}={getattr(self, key)!r} is not valid; "
                                  f"valid: {', '.join(map(str, choices))}")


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


class Algorithm:
    name = "base"
    Config: type[AlgoConfig] = AlgoConfig
    unit = "steps"      # the unit of `total_steps` (iterations, rounds, epochs)
    learns_from_demos = True  # False: an oracle teaches it (DAgger); the demo count is moot
    total_steps: int

    def __init__(self, cfg: AlgoConfig, ctx: Context):
        self.cfg = cfg
        self.ctx = ctx
        self.device = ctx.device
        self.step = 0

    def train_until(self, step: int) -> None:
        """Advance training to `step` (<= total_steps)."""
        raise NotImplementedError

    def acting_policy(self):
        """The acting policy: a `TensorDictModuleBase` that reads `observation` and writes
        `action` and has `reset(n, seeds)`: n rollouts, each with its own seed, so rollout i
        draws the same numbers whatever n is (see `algorithms.common.policy.ActingPolicy`)."""
        raise NotImplementedError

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
        optimiser or buffer state. `best.pt` and `evaluate.py` go through these."""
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


NOT_ALGORITHMS = {"common", "bench", "gpu_check"}  # modules of the package that register none


def registered() -> list[str]:
    """Every algorithm the package defines (its modules imported first: a fresh process has
    registered only those it has used)."""
    import pkgutil

    import algorithms

    for mod in pkgutil.iter_modules(algorithms.__path__):
        if mod.name not in NOT_ALGORITHMS:
            importlib.import_module(f"algorithms.{mod.name}")
    return sorted(REGISTRY)


def typed_config(cfg) -> AlgoConfig:
    """`cfg.algo` (a DictConfig or dict with `name`) -> the algorithm's validated dataclass."""
    raw = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else dict(cfg)
    cls = algorithm_class(raw.get("name", ""))
    valid = [f.name for f in dataclasses.fields(cls.Config)]
    unknown = sorted(set(raw) - set(valid))
    if unknown:
        near = difflib.get_close_matches(unknown[0], valid, n=1)
        raise AlgoConfigError(f"algo.{unknown[0]} is not a setting of {cls.name}"
                              f"{f' (did you mean algo.{near[0]}?)' if near else ''}; valid keys: "
                              f"{', '.join(valid)}")
    missing = [f.name for f in dataclasses.fields(cls.Config) if f.name not in raw]
    if missing:
        raise AlgoConfigError(
            f"algo.{missing[0]} of {cls.name} has no value: hyperparameters are set in "
            f"conf/train/algo/{cls.name}.yaml, training lengths in "
            f"conf/train/budget/<budget>/{cls.name}.yaml (missing: {', '.join(missing)})")
    try:
        typed = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(cls.Config), raw))
    except OmegaConfBaseException as err:
        raise AlgoConfigError(f"bad value in algo: {err.msg if hasattr(err, 'msg') else err}") from err
    typed.validate()
    return typed


def algo_config(name: str, budget: str = "paper", **overrides) -> AlgoConfig:
    """`name`'s typed config as `train.py algo=<name> budget=<budget>` composes it (its
    hyperparameters, then the budget's training length), with `overrides` on top."""
    from bimanual.config import CONF_DIR

    files = [CONF_DIR / "algo" / f"{name}.yaml", CONF_DIR / "budget" / budget / f"{name}.yaml"]
    for f in files:
        if not f.exists():
            raise AlgoConfigError(f"no {f.relative_to(CONF_DIR.parent.parent)}: algo={name} or "
                                  f"budget={budget} is not defined; algorithms: {', '.join(registered())}")
    return typed_config(OmegaConf.merge(*map(OmegaConf.load, files), overrides))


def build(cfg, ctx: Context) -> Algorithm:
    typed = cfg if isinstance(cfg, AlgoConfig) else typed_config(cfg)
    return algorithm_class(typed.name)(typed, ctx)
