"""bimanual.stats: the one mean +- SE rule, and how an undefined SE reaches results.json."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bimanual.stats import json_number, mean_se, mean_std


def test_mean_se_is_the_sample_std_over_sqrt_n(rng):
    x = rng.normal(3.0, 2.0, size=17)
    m, se, n = mean_se(x.tolist())
    assert n == 17 and m == pytest.approx(x.mean())
    assert se == pytest.approx(np.std(x, ddof=1) / math.sqrt(17))
    assert mean_se([1.0, 3.0]) == (2.0, 1.0, 2)
    assert mean_std([1.0, 3.0]) == (2.0, math.sqrt(2.0), 2)


def test_one_value_has_no_se_and_non_finite_values_are_left_out():
    m, se, n = mean_se([4.0])
    assert (m, n) == (4.0, 1) and math.isnan(se)  # no spread from one value: not 0
    assert math.isnan(mean_std([4.0])[1])
    m, se, n = mean_se([])
    assert n == 0 and math.isnan(m) and math.isnan(se)
    assert mean_se([1.0, None, float("nan"), 3.0, float("inf")]) == (2.0, 1.0, 2)
    assert mean_se(v for v in (1.0, 3.0)) == (2.0, 1.0, 2)  # any iterable


def test_an_undefined_se_is_null_in_json():
    assert json_number(1.5) == 1.5 and isinstance(json_number(np.float32(2.0)), float)
    assert json_number(float("nan")) is None and json_number(float("inf")) is None
    assert json_number(None) is None
    from algorithms.common.evaluation import describe

    record = describe({"step": 1, "return_mean": 2.0, "return_se": mean_se([2.0])[1],
                       "returns": [2.0]}, per_rollout=True)
    assert record["return_se"] is None
    assert json.loads(json.dumps(record, allow_nan=False)) == record  # valid JSON
    assert describe({"return_se": 0.5})["return_se"] == 0.5
