"""ACT's settings: the schema (types, one-line descriptions, `validate()`),
torch-free so that a command line is checked before torch loads. The values live in
conf/train/algo/act.yaml and conf/train/budget/<budget>/act.yaml."""
from __future__ import annotations

from dataclasses import dataclass

from algorithms.config import ACTIVATIONS, AlgoConfigError, config_for, setting
from algorithms.config.chunked import ChunkedConfig


@config_for("act")
@dataclass
class ACTConfig(ChunkedConfig):
    hidden: int = setting("transformer model width")
    heads: int = setting("attention heads")
    ff: int = setting("feed-forward width of each transformer layer")
    enc_layers: int = setting("transformer encoder layers")
    dec_layers: int = setting("transformer decoder layers")
    latent: int = setting("CVAE latent size (z = 0 at acting time)")
    dropout: float = setting("transformer dropout rate")
    activation: str = setting("transformer feed-forward activation")
    kl_weight: float = setting("weight of the CVAE's KL term")
    temporal_ensemble: bool = setting("average overlapping chunks' actions when acting")
    ensemble_k: float = setting("temporal-ensembling weights exp(-k i), i = 0 the oldest")

    def validate(self) -> None:
        super().validate()
        self.need_positive("hidden", "heads", "ff", "enc_layers", "dec_layers", "latent")
        if self.hidden % self.heads:
            raise AlgoConfigError(f"algo.hidden={self.hidden} is not divisible by "
                                  f"algo.heads={self.heads}")
        self.need_range("dropout", 0.0, 1.0, hi_open=True)
        self.need_choice("activation", [a for a in ACTIVATIONS if a in ("relu", "gelu")])
        if self.kl_weight < 0 or self.ensemble_k < 0:
            raise AlgoConfigError("algo.kl_weight and algo.ensemble_k must be >= 0")
