"""The paper's protocol over logged runs: hyperparameter search analysis, covering arrays and
the sensitivity design, aggregation and the report (tables, figures, one HTML page)."""

import bimanual  # noqa: E402,F401  (first: pins the CPU numerics before numpy and torch load)
