"""Hydra's handle on the Optuna sweeper (`hydra/sweeper=bimanual_optuna`).

Hydra imports every module of its plugin namespace when any command starts, so this one stays
light: the search itself (`sweeps.optuna_sweep`, which loads Optuna) is imported only when a
sweep is made, and `--help` or a plain run never pays for it.
"""
from __future__ import annotations

from typing import Any

from hydra.plugins.sweeper import Sweeper


class OptunaSweeper(Sweeper):
    def __init__(self, **settings: Any) -> None:
        from sweeps.optuna_sweep import StudySweeper

        self.search = StudySweeper(**settings)

    def setup(self, *, hydra_context, task_function, config) -> None:
        self.search.setup(hydra_context=hydra_context, task_function=task_function, config=config)

    def sweep(self, arguments: list[str]) -> Any:
        return self.search.sweep(arguments)
