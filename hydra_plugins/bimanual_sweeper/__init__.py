"""Registers `hydra/sweeper=bimanual_optuna` (Hydra finds plugins in the `hydra_plugins`
namespace). `optuna_sweeper.py` beside this file is the sweeper's light handle; the search
(`sweeps.optuna_sweep`) is imported when a sweep starts, so a plain run never loads Optuna."""
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

from hydra.core.config_store import ConfigStore


@dataclass
class SamplerConf:
    name: str = "tpe"              # tpe | random
    seed: Optional[int] = 0        # the sampler's own seed (null: fresh each invocation)
    n_startup_trials: int = 10     # TPE: random trials before the model takes over


@dataclass
class OptunaSweeperConf:
    _target_: str = "hydra_plugins.bimanual_sweeper.optuna_sweeper.OptunaSweeper"
    study_name: str = "study"
    storage: str = "sqlite:///outputs/optuna/study.db"   # sqlite path or any RDB URL
    direction: str = "maximize"
    n_trials: int = 20             # finished trials the study should hold; a rerun adds the rest
    n_jobs: int = 1                # trials asked together and launched as one batch
    heartbeat_s: int = 60          # a running trial proves it is alive this often
    grace_s: int = 180             # a trial silent this long is stale: failed, then retried
    max_retry: int = 1             # retries of a stale trial (a killed sweep) before it stays failed
    sampler: SamplerConf = field(default_factory=SamplerConf)
    params: Dict[str, str] = field(default_factory=dict)   # key: choice(..) | range(..) | interval(..)
    widths: Dict[str, Any] = field(default_factory=dict)   # key: {layers: choice(..), units: choice(..)}


ConfigStore.instance().store(group="hydra/sweeper", name="bimanual_optuna", node=OptunaSweeperConf,
                             provider="bimanual")
