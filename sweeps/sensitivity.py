"""The sensitivity design (paper §V-C, Table III): one training run per row.

    python train.py -m experiment=sensitivity algo=<algo>       # every row of the design
    python train.py experiment=sensitivity algo=<algo> sensitivity.row=5   # row 5 alone

`conf/sensitivity/<algo>.yaml` lists the k hyperparameters of the algorithm that are perturbed
and how; each is a column of `sweeps.covering.design(k)` (the full 2^k factorial for k <= 4,
else a strength-3 covering array) and takes two levels (0: low, 1: high):
- numeric (`numeric`, or a mapping with the options below): v (1 - p) and v (1 + p), where v is
  the value in the composed `algo` config (the paper's best, a `tuned=<study>` set, a command-line
  override) and p = `sensitivity.perturbation` (0.15). A list (layer widths) is perturbed entry
  by entry. Then clipped to [`min`, `max`]; integer settings rounded half up;
  `divisible_by: <key>` rounds to the nearest multiple of the lcm of that key's levels (ACT's
  hidden 128 with heads 3 / 5 -> 105 / 150, so every row divides). A value of 0 has no +-15 %:
  `zero_levels: [a, b]` gives its pair.
- categorical (`[a, b]`): the two options, in that order.

`apply_row(cfg)` (the first thing `train.py` does) writes the row's values into `cfg.algo`, so
the run's `config.yaml` holds them, and returns the record stored as `results["sensitivity"]`:
    {"row": 5, "rows": 12, "design": "covering t=3" | "factorial", "k": 7, "perturbation": 0.15,
     "levels": {"algo.lr": 0, ...}, "values": {"algo.lr": 4.25e-4, ...},
     "centre": {"algo.lr": 5e-4, ...}}
Every row of the design is checked against the algorithm's typed config first, so a design that
cannot work fails at its first job, naming the key and the file to change. Without a
`sensitivity` node (any other run) it returns None and changes nothing.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf, open_dict

from algorithms.config import AlgoConfig, AlgoConfigError, typed_config
from sweeps import covering

ROOT = Path(__file__).resolve().parents[1]
SPEC_DIR = ROOT / "conf" / "sensitivity"
PERTURBATION = 0.15  # the paper's +-15 % (used when the config does not say)
STRENGTH = 3         # of the covering array (the paper's NIST arrays: t = 3)
NUMERIC_OPTIONS = ("min", "max", "zero_levels", "divisible_by")


class SensitivityError(ValueError):
    """A design row that cannot run; raised before any training."""


@dataclass(frozen=True)
class Factor:
    """One column of the design: an `algo` key and how its two levels are made."""

    key: str
    options: tuple | None = None        # categorical: (level 0, level 1)
    min: float | None = None            # numeric: clip range
    max: float | None = None
    zero_levels: tuple | None = None    # numeric: the pair used when the value is 0
    divisible_by: str | None = None     # numeric: keep a multiple of this key's levels


# -------------------------------------------------------------------------- the design file
def spec_path(algo: str) -> Path:
    """conf/sensitivity/<algo>.yaml (relative to the repository when it lies inside it, for
    messages that name the file to change)."""
    path = SPEC_DIR / f"{algo}.yaml"
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def load_factors(algo: str) -> list[Factor]:
    """The columns of `conf/sensitivity/<algo>.yaml`, in file order."""
    path = spec_path(algo)
    if not (ROOT / path).exists():
        have = ", ".join(sorted(p.stem for p in SPEC_DIR.glob("*.yaml"))) or "none"
        raise SensitivityError(f"algorithm {algo!r} has no sensitivity design: {path} does not "
                               f"exist (designs: {have}); write one listing the hyperparameters "
                               f"to perturb")
    raw = OmegaConf.to_container(OmegaConf.load(ROOT / path))
    return parse_factors(raw, path)


def parse_factors(raw: Any, source: Path | str) -> list[Factor]:
    how_to = ("map each algo key to `numeric`, to a mapping of "
              f"{', '.join(NUMERIC_OPTIONS)}, or to its two options [a, b]")
    if not isinstance(raw, dict) or not raw:
        raise SensitivityError(f"{source} lists no hyperparameters: {how_to}")
    factors = []
    for key, how in raw.items():
        if how == "numeric":
            factors.append(Factor(key))
        elif isinstance(how, list):
            if len(how) != 2 or how[0] == how[1]:
                raise SensitivityError(f"{source}: {key}: {how} must be two different options")
            factors.append(Factor(key, options=tuple(how)))
        elif isinstance(how, dict):
            unknown = sorted(set(how) - set(NUMERIC_OPTIONS))
            if unknown:
                raise SensitivityError(f"{source}: {key}.{unknown[0]} is not an option; valid: "
                                       f"{', '.join(NUMERIC_OPTIONS)}")
            zero = how.get("zero_levels")
            if zero is not None and (not isinstance(zero, list) or len(zero) != 2):
                raise SensitivityError(f"{source}: {key}.zero_levels={zero} must be a pair [a, b]")
            factors.append(Factor(key, min=how.get("min"), max=how.get("max"),
                                  zero_levels=tuple(zero) if zero is not None else None,
                                  divisible_by=how.get("divisible_by")))
        else:
            raise SensitivityError(f"{source}: {key}: {how!r} is not understood; {how_to}")
    return factors


# ---------------------------------------------------------------------------------- levels
def levels(factors: list[Factor], centre: AlgoConfig, perturbation: float,
           source: Path | str = "the design") -> dict[str, tuple]:
    """key -> (level 0 value, level 1 value), around the values of the typed config `centre`."""
    if not 0 < perturbation < 1:
        raise SensitivityError(f"sensitivity.perturbation={perturbation} must lie in (0, 1)")
    settings = [f.name for f in dataclasses.fields(centre)]
    for f in factors:
        for key in (f.key, f.divisible_by):
            if key is not None and (key not in settings or key == "name"):
                raise SensitivityError(f"{source}: algo.{key} is not a setting of {centre.name}; "
                                       f"valid keys: {', '.join(settings[1:])}")
    out: dict[str, tuple] = {}
    for f in sorted(factors, key=lambda f: f.divisible_by is not None):  # divisors first
        value = getattr(centre, f.key)
        if f.options is not None:
            out[f.key] = f.options
            continue
        step = 1
        if f.divisible_by is not None:
            divisor = out.get(f.divisible_by, (getattr(centre, f.divisible_by),) * 2)
            if not all(isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in divisor):
                raise SensitivityError(f"{source}: {f.key}.divisible_by={f.divisible_by}: "
                                       f"algo.{f.divisible_by} must be a positive integer")
            step = math.lcm(*divisor)
        out[f.key] = tuple(_perturbed(f, value, sign * perturbation, level, step, source)
                           for level, sign in ((0, -1), (1, 1)))
        if out[f.key][0] == out[f.key][1]:
            raise SensitivityError(
                f"{source}: both levels of algo.{f.key} are {out[f.key][0]} (algo.{f.key}={value} "
                f"+-{perturbation:.0%}, rounded and clipped): the column would change nothing; "
                f"widen its min/max, give it zero_levels, or drop it from {source}")
    return {f.key: out[f.key] for f in factors}


def _perturbed(f: Factor, value, change: float, level: int, step: int, source):
    if isinstance(value, list):
        return [_perturbed(f, v, change, level, step, source) for v in value]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SensitivityError(f"{source}: algo.{f.key}={value!r} is not numeric: list its two "
                               f"options instead ({f.key}: [a, b])")
    if value == 0:
        if f.zero_levels is None:
            raise SensitivityError(f"{source}: algo.{f.key}=0 has no +-{abs(change):.0%}: give "
                                   f"{f.key} a zero_levels pair [a, b] in {source}")
        return type(value)(f.zero_levels[level])
    x = value * (1 + change)
    if f.min is not None:
        x = max(x, f.min)
    if f.max is not None:
        x = min(x, f.max)
    if isinstance(value, int):
        return max(step, step * math.floor(x / step + 0.5))
    return float(f"{x:.12g}")  # 5e-4 x 0.85 = 4.25e-4, not 4.2499999999999997e-4


# --------------------------------------------------------------------------------- the rows
def apply_row(cfg) -> dict | None:
    """Perturb `cfg.algo` in place to the design row `cfg.sensitivity.row`; returns the record
    of the row (its index, levels and values) or None when the run is not a design row."""
    sens = cfg.get("sensitivity")
    if sens is None:
        return None
    name = str(cfg.algo.name)
    path = spec_path(name)
    factors = load_factors(name)
    perturbation = float(sens.get("perturbation", PERTURBATION))
    strength = int(sens.get("strength", STRENGTH))
    rows, design_name = covering.design(len(factors), strength)
    row = sens.get("row")
    span = f"0..{len(rows) - 1}"
    if row is None:
        raise SensitivityError(f"sensitivity.row is not set: pass sensitivity.row=<{span}> for one "
                               f"row of the {name} design, or run all {len(rows)} with -m")
    if isinstance(row, bool) or not isinstance(row, int) or not 0 <= row < len(rows):
        raise SensitivityError(f"sensitivity.row={row} is out of range: the {name} design "
                               f"({design_name}, k={len(factors)}) has {len(rows)} rows, "
                               f"sensitivity.row={span}")
    centre = typed_config(cfg.algo)  # the unperturbed config must be valid as it is
    pairs = levels(factors, centre, perturbation, path)
    raw = OmegaConf.to_container(cfg.algo, resolve=True)
    for r, bits in enumerate(rows.tolist()):  # every row, so a bad design fails at any job
        values = {f.key: pairs[f.key][b] for f, b in zip(factors, bits)}
        try:
            typed_config({**raw, **values})
        except AlgoConfigError as err:
            raise SensitivityError(f"row {r} of the {name} design is impossible: {err}; change "
                                   f"the levels in {path}") from err
    bits = rows[row].tolist()
    values = {f.key: pairs[f.key][b] for f, b in zip(factors, bits)}
    with open_dict(cfg.algo):
        for key, value in values.items():
            cfg.algo[key] = value
    return {"row": row, "rows": len(rows), "design": design_name, "k": len(factors),
            "perturbation": perturbation,
            "levels": {f"algo.{f.key}": b for f, b in zip(factors, bits)},
            "values": {f"algo.{k}": v for k, v in values.items()},
            "centre": {f"algo.{f.key}": getattr(centre, f.key) for f in factors}}


def design_rows(algo: str, strength: int = STRENGTH) -> str:
    """The rows of `algo`'s design as a sweep ("0,1,...,N-1"): the resolver
    `${sensitivity_rows:<algo>,<strength>}` of conf/train/experiment/sensitivity.yaml."""
    rows, _ = covering.design(len(load_factors(str(algo))), int(strength))
    return ",".join(str(r) for r in range(len(rows)))


OmegaConf.register_new_resolver("sensitivity_rows", design_rows, replace=True)
