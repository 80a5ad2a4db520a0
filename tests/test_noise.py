"""Empirical noise draws stay inside the configured ranges and fill them."""
import math

import numpy as np
import pytest

from bimanual.config import load_env_config
from bimanual.noise import NoiseModel
from bimanual.rotations import quat_to_mat

N = 10_000


@pytest.fixture(scope="module")
def high():
    return load_env_config("high_noise").noise


def _fills(x, lo, hi, frac=0.02):
    span = hi - lo
    return x.min() >= lo - 1e-12 and x.max() <= hi + 1e-12 and \
        x.min() < lo + frac * span and x.max() > hi - frac * span


def test_action_velocity_scale_and_bias(high):
    noise = NoiseModel(high, np.random.default_rng(0))
    v = np.ones((N, 3))
    lo, hi = high.action.scale
    b = high.action.bias
    out = noise.vector(v, high.action.scale, b, "action")
    assert _fills(out, lo - b, hi + b, frac=0.03)
    scale_only = noise.vector(v, high.action.scale, 0.0, "action")
    assert _fills(scale_only, lo, hi)
    bias_only = noise.vector(np.zeros((N, 3)), [1.0, 1.0], b, "action")
    assert _fills(bias_only, -b, b)


def _rpy(m):
    """Static sxyz angles of rotation matrices (R = Rz Ry Rx)."""
    roll = np.arctan2(m[:, 2, 1], m[:, 2, 2])
    pitch = -np.arcsin(np.clip(m[:, 2, 0], -1, 1))
    yaw = np.arctan2(m[:, 1, 0], m[:, 0, 0])
    return np.stack([roll, pitch, yaw], axis=1)


@pytest.mark.parametrize("which", ["action", "observation"])
def test_rotation_noise_angles(high, which):
    noise = NoiseModel(high, np.random.default_rng(1))
    deg = getattr(high, which).rpy_deg
    q = np.tile([1.0, 0, 0, 0], (N, 1))
    angles = np.degrees(_rpy(quat_to_mat(noise.rotation(q, deg))))
    for k in range(3):
        assert _fills(angles[:, k], -deg, deg)


def test_observation_wrench_terms(high):
    noise = NoiseModel(high, np.random.default_rng(2))
    w = np.ones((N, 2, 6))
    out = np.stack([noise.wrench(w[i]) for i in range(2000)])
    o = high.observation
    assert _fills(out[..., :3], o.force_scale[0] - o.force_bias, o.force_scale[1] + o.force_bias, 0.05)
    assert _fills(out[..., 3:], o.torque_scale[0] - o.torque_bias, o.torque_scale[1] + o.torque_bias, 0.05)


def test_zero_noise_is_identity():
    z = load_env_config("zero_noise").noise
    noise = NoiseModel(z, np.random.default_rng(0))
    v, q = np.ones((2, 3)), np.array([[1.0, 0, 0, 0]] * 2)
    dq, dv = noise.action(q, v)
    assert np.array_equal(dq, q) and np.array_equal(dv, v)
    assert noise.obs_off and noise.action_off


def test_bias_per_episode_is_constant_within_an_episode(high):
    cfg = load_env_config("high_noise", ["noise.bias_per_episode=true"]).noise
    noise = NoiseModel(cfg, np.random.default_rng(3))
    noise.new_episode()
    zero = np.zeros((2, 3))
    a = [noise.vector(zero, [1.0, 1.0], cfg.action.bias, "action") for _ in range(5)]
    assert all(np.array_equal(a[0], x) for x in a) and np.abs(a[0]).max() <= cfg.action.bias
    noise.new_episode()
    assert not np.array_equal(a[0], noise.vector(zero, [1.0, 1.0], cfg.action.bias, "action"))
    assert math.isfinite(a[0].sum())
