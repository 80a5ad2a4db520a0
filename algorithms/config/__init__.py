"""The algorithms' config schemas, importable without torch.

A command line is checked before anything heavy loads, so a bad setting answers at once.
Each `algorithms/config/<name>.py` holds one algorithm's schema: a dataclass giving each
field's type, a one-line description and `validate()`, and no values. The values live in
`conf/train/algo/<name>.yaml` (hyperparameters) and `conf/train/budget/<budget>/<name>.yaml`
(training lengths). An unknown key, a missing value or an impossible one fails here, naming
the key and the fix.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import importlib
import pkgutil
from dataclasses import dataclass
from typing import ClassVar

from omegaconf import MISSING, OmegaConf
from omegaconf.errors import OmegaConfBaseException

ACTIVATIONS = ("tanh", "relu", "gelu", "mish")  # `algorithms.common.networks` builds these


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
    learns_from_demos: ClassVar[bool] = True  # False: an oracle teaches it (DAgger)
    # settings added after records were made without them, with the value those records
    # behaved as: a saved config that lacks one reads as having it (conf/ always sets them)
    added_settings: ClassVar[dict] = {}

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


CONFIGS: dict[str, type[AlgoConfig]] = {}  # name -> schema, filled as the modules import


def config_for(name: str):
    """Class decorator: the schema of algorithm `name` (in `algorithms/config/<name>.py`)."""
    def put(cls: type[AlgoConfig]) -> type[AlgoConfig]:
        CONFIGS[name] = cls
        return cls
    return put


def config_class(name: str) -> type[AlgoConfig]:
    """The schema of algorithm `name`, imported from `algorithms.config.<name>` on first use."""
    if name not in CONFIGS and isinstance(name, str) and name.isidentifier():
        try:
            importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"{__name__}.{name}":
                raise
    if name not in CONFIGS:
        raise AlgoConfigError(f"unknown algorithm {name!r}; available: {', '.join(registered_names())}")
    return CONFIGS[name]


def registered_names() -> list[str]:
    """Every algorithm with a schema here (all modules of the package imported first)."""
    for mod in pkgutil.iter_modules(__path__):
        importlib.import_module(f"{__name__}.{mod.name}")
    return sorted(CONFIGS)


def learns_from_demos(name: str) -> bool:
    """False for an algorithm taught by an oracle (DAgger): its demo count is moot."""
    return config_class(name).learns_from_demos


def typed_config(cfg) -> AlgoConfig:
    """`cfg.algo` (a DictConfig or dict with `name`) -> the algorithm's validated dataclass."""
    raw = OmegaConf.to_container(cfg, resolve=True) if OmegaConf.is_config(cfg) else dict(cfg)
    name = raw.get("name", "")
    cls = config_class(name)
    raw = with_added_settings(raw)
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(raw) - set(valid))
    if unknown:
        near = difflib.get_close_matches(unknown[0], valid, n=1)
        raise AlgoConfigError(f"algo.{unknown[0]} is not a setting of {name}"
                              f"{f' (did you mean algo.{near[0]}?)' if near else ''}; valid keys: "
                              f"{', '.join(valid)}")
    missing = [k for k in valid if k not in raw]
    if missing:
        raise AlgoConfigError(
            f"algo.{missing[0]} of {name} has no value: hyperparameters are set in "
            f"conf/train/algo/{name}.yaml, training lengths in "
            f"conf/train/budget/<budget>/{name}.yaml (missing: {', '.join(missing)})")
    try:
        typed = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(cls), raw))
    except OmegaConfBaseException as err:
        raise AlgoConfigError(f"bad value in algo: {err.msg if hasattr(err, 'msg') else err}") from err
    check_finite(typed)
    typed.validate()
    return typed


def with_added_settings(raw: dict) -> dict:
    """An algorithm's saved settings with those added since it was saved (the value it
    behaved as); an unknown algorithm's unchanged (`typed_config` names the error)."""
    try:
        added = config_class(raw.get("name", "")).added_settings
    except AlgoConfigError:
        return raw
    return {**added, **raw}


def check_finite(typed: AlgoConfig) -> None:
    """No setting of an algorithm is NaN or infinite (a rate of inf trains on NaN losses and
    fails only at the first evaluation): caught with the others, before anything runs."""
    for f in dataclasses.fields(typed):
        value = getattr(typed, f.name)
        for x in value if isinstance(value, (list, tuple)) else [value]:
            if isinstance(x, float) and not math.isfinite(x):
                raise AlgoConfigError(f"algo.{f.name}={value} must be a finite number")


def algo_config(name: str, budget: str = "paper", **overrides) -> AlgoConfig:
    """`name`'s typed config as `train.py algo=<name> budget=<budget>` composes it (its
    hyperparameters, then the budget's training length), with `overrides` on top."""
    from bimanual.config import CONF_DIR

    files = [CONF_DIR / "algo" / f"{name}.yaml", CONF_DIR / "budget" / budget / f"{name}.yaml"]
    for f in files:
        if not f.exists():
            raise AlgoConfigError(f"no {f.relative_to(CONF_DIR.parent.parent)}: algo={name} or "
                                  f"budget={budget} is not defined; algorithms: "
                                  f"{', '.join(registered_names())}")
    return typed_config(OmegaConf.merge(*map(OmegaConf.load, files), overrides))
