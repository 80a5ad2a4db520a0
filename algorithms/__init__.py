"""Imitation learning algorithms over shared pieces (networks, normalisers, evaluation,
checkpoints). Each algorithm module reads like a short paper appendix and exposes the same
small surface to `train.py` (see `algorithms.common.base.Algorithm`)."""

import bimanual  # noqa: E402,F401  (first: pins the CPU numerics before numpy and torch load)
