"""Held-out validation metrics, hand-computed on tiny data: the action errors, the mean-action
baseline, the rows used, and a BC record whose prediction is known."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from algorithms.common.validation import HeldOut, action_errors, mean_action_nll, validate
from helpers import context, make

IDENTITY = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]  # the first two columns of I, row by row


def rot_z(theta: float) -> list[float]:
    c, s = math.cos(theta), math.sin(theta)
    return [c, -s, s, c, 0.0, 0.0]


def action(rot_left, vel_left, rot_right, vel_right) -> list[float]:
    return [*rot_left, *vel_left, *rot_right, *vel_right]


def test_action_errors_split_velocity_and_rotation():
    target = torch.tensor([action(IDENTITY, [0, 0, 0], IDENTITY, [0, 0, 0]),
                           action(IDENTITY, [0, 0, 0], IDENTITY, [0, 0, 0])])
    pred = torch.tensor([action(rot_z(0.2), [0.3, 0.4, 0], IDENTITY, [0, 0, 0]),
                         action(IDENTITY, [0, 0, 0], rot_z(-0.6), [0, 0, 1.0])])
    e = action_errors(pred, target)
    # |v - v*| per arm and row: 0.5, 0, 0, 1 -> 0.375; angles 0.2, 0, 0, 0.6 -> 0.2
    assert e["pos_err"] == pytest.approx(0.375)
    assert e["rot_err"] == pytest.approx(0.2, abs=1e-7)
    # a scaled (unnormalised) 6-D encoding is the same rotation: Gram-Schmidt, as the env
    scaled = torch.tensor([action([3 * v for v in rot_z(0.2)], [0, 0, 0], IDENTITY, [0, 0, 0])])
    assert action_errors(scaled, target[:1])["rot_err"] == pytest.approx(0.1, abs=1e-7)


def test_mean_action_nll_is_the_gaussian_of_the_training_actions():
    train = torch.tensor([[0.0, 1.0], [2.0, 3.0]])  # mean (1, 2), std (sqrt 2, sqrt 2)
    target = torch.tensor([[1.0, 2.0]])
    by_hand = 2 * (0.5 * math.log(2 * math.pi) + math.log(math.sqrt(2.0)))
    assert mean_action_nll(target, train) == pytest.approx(by_hand, rel=1e-6)


def test_heldout_rows_are_evenly_spaced_and_capped():
    data = {"action": torch.zeros(101, 18)}
    held = HeldOut.from_data(data, torch.ones(5, 18), max_rows=5)
    assert held.rows.tolist() == [0, 25, 50, 75, 100]
    assert torch.equal(held.mean_action, torch.ones(18))
    assert len(HeldOut.from_data(data, torch.ones(5, 18), max_rows=1000).rows) == 101


class _Data:
    def __init__(self, obs, act):
        self.data = TensorDict({"observation": obs, "action": act,
                                "episode": torch.zeros(len(obs), dtype=torch.long)}, [len(obs)])


def test_bc_record_against_its_known_prediction():
    """An untrained BC net predicts 0 (zero-initialised output layer), so its held-out errors
    are those of the zero action, and its loss is the unit Gaussian's NLL."""
    g = torch.Generator().manual_seed(0)
    train = _Data(torch.randn(50, 36, generator=g), torch.randn(50, 18, generator=g))
    val_act = torch.tensor([action(rot_z(0.5), [0.1, 0, 0], IDENTITY, [0, 0.2, 0])] * 4)
    val = _Data(torch.randn(4, 36, generator=g), val_act).data
    algo = make("bc", dict(hidden=[8], iterations=1), context(train))
    held = HeldOut.from_data(val, train.data["action"], max_rows=4)
    rec = validate(algo, held, k=0)
    zero = action_errors(torch.zeros(4, 18), val_act)
    assert rec["val/pos_err"] == pytest.approx(zero["pos_err"])
    assert rec["val/rot_err"] == pytest.approx(zero["rot_err"])
    unit_nll = float((0.5 * val_act ** 2 + 0.5 * math.log(2 * math.pi)).sum(-1).mean())
    assert rec["val/loss"] == pytest.approx(unit_nll, rel=1e-5)
    base = action_errors(train.data["action"].mean(0).expand(4, 18), val_act)
    assert rec["val/baseline_pos_err"] == pytest.approx(base["pos_err"])
    assert rec["val/baseline_rot_err"] == pytest.approx(base["rot_err"])
    assert rec["val/baseline_loss"] == pytest.approx(mean_action_nll(val_act, train.data["action"]))
    assert rec["val/log_std_mean"] == 0.0
    assert all(np.isfinite(v) for v in rec.values())
