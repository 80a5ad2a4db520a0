"""The paper's protocol over logged runs: hyperparameter search analysis, covering arrays and
the sensitivity design, aggregation and the report (tables, figures, one HTML page)."""
