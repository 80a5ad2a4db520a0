"""A run's logs: TorchRL's loggers side by side (CSV always; wandb, offline by default, and
TensorBoard when chosen in `conf/train/logger/`), and the record TensorBoard's HParams table
compares runs by."""
from __future__ import annotations

import os
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from algorithms.common.run_settings import ConfigError


class Loggers:
    """TorchRL loggers side by side: CSV always, wandb (offline by default), TensorBoard."""

    def __init__(self, cfg, run_dir: Path, name: str):
        from torchrl.record.loggers import CSVLogger

        self.backends = []
        for b in cfg.logger.backends:
            if b == "csv":
                self.backends.append(CSVLogger(name, log_dir=str(run_dir / "logs")))
            elif b == "wandb":
                if os.environ.get("WANDB_MODE") == "disabled":
                    continue
                from torchrl.record.loggers import WandbLogger
                self.backends.append(WandbLogger(name, offline=os.environ.get("WANDB_MODE") != "online",
                                                 save_dir=str(run_dir), project=cfg.logger.project,
                                                 config=OmegaConf.to_container(cfg, resolve=True)))
            elif b == "tensorboard":
                from torchrl.record.loggers import TensorboardLogger
                self.backends.append(TensorboardLogger(name, log_dir=str(run_dir / "tensorboard")))
            else:
                raise ConfigError(f"unknown logger backend {b!r}; valid: csv, wandb, tensorboard")

    def __call__(self, metrics: dict, step: int) -> None:
        for b in self.backends:
            for k, v in metrics.items():
                b.log_scalar(k, float(v), step=step)

    def hparams(self, params: dict, metrics: dict) -> None:
        """The run's record for TensorBoard's HParams table (settings beside their outcome);
        wandb keeps the whole config already, CSV has results.json beside it."""
        from torchrl.record.loggers import TensorboardLogger

        flat = {k: v if isinstance(v, (int, float, str, bool)) else str(v) for k, v in params.items()}
        for b in self.backends:
            if isinstance(b, TensorboardLogger):
                b.experiment.add_hparams(flat, metrics, run_name=".")
                b.experiment.flush()


def cut_csv_logs(run_dir: Path, step: int) -> int:
    """On resume: drop the CSV rows a killed run logged after its checkpoint (`step`), which
    the resumed run logs again; a row whose step cannot be read is kept. Returns the rows cut."""
    from bimanual.files import write_text_atomic

    cut = 0
    for path in sorted((Path(run_dir) / "logs").glob("*/scalars/**/*.csv")):
        lines = path.read_text().splitlines(keepends=True)
        kept = []
        for line in lines:
            try:
                after = float(line.split(",", 1)[0]) > step
            except ValueError:
                after = False
            if not after:
                kept.append(line)
        if len(kept) < len(lines):
            cut += len(lines) - len(kept)
            write_text_atomic(path, "".join(kept))
    return cut


def hparam_record(cfg: DictConfig, budget: str) -> dict:
    """What the HParams table compares runs by: the protocol's keys and every algorithm key."""
    algo = OmegaConf.to_container(cfg.algo, resolve=True)
    return {"algo": cfg.algo.name, "env": cfg.env.name, "demos": int(cfg.demos),
            "seed": int(cfg.seed), "budget": budget,
            **{f"algo.{k}": v for k, v in algo.items() if k != "name"}}
