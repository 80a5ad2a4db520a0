"""Sensitivity design rows (placeholder until the design lands)."""
from __future__ import annotations


def apply_row(cfg) -> dict | None:
    """Perturb `cfg.algo` in place to the design row `cfg.sensitivity.row`; returns the record
    of the row (its index, levels and values) or None when the run is not a design row."""
    return None
