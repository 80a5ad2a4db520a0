"""6-D rotations and quaternion helpers, against hand computations."""
import math

import numpy as np

from bimanual.rotations import (IDENTITY_6D, quat_mul, quat_normalize, quat_to_6d, quat_to_mat,
                                sixd_to_quat, yaw_quat)
from bimanual.task import decode_action, encode_rotation


def test_identity_and_a_yaw_by_hand():
    assert np.allclose(quat_to_6d(np.array([1.0, 0, 0, 0])), IDENTITY_6D)
    # yaw 90 deg: columns (0, 1, 0) and (-1, 0, 0) -> row-major [R00, R01, R10, R11, R20, R21]
    assert np.allclose(quat_to_6d(yaw_quat(math.pi / 2)), [0, -1, 1, 0, 0, 0], atol=1e-12)


def test_round_trip_and_gram_schmidt(rng):
    q = quat_normalize(rng.normal(size=(500, 4)))
    q = np.where(q[:, :1] < 0, -q, q)
    back, invalid = sixd_to_quat(quat_to_6d(q))
    assert not invalid.any() and np.allclose(back, q, atol=1e-12)
    # a scaled, skewed 6-D vector decodes to the Gram-Schmidt rotation
    x = quat_to_6d(q[0]).reshape(3, 2)
    skew = np.stack([3.0 * x[:, 0], 0.5 * x[:, 1] + 0.7 * x[:, 0]], axis=1).reshape(6)
    back, _ = sixd_to_quat(skew)
    assert np.allclose(back, q[0], atol=1e-12)


def test_zero_6d_is_identity_and_flagged():
    q, invalid = sixd_to_quat(np.zeros(6))
    assert invalid and np.allclose(q, [1, 0, 0, 0])


def test_fast_decoder_matches_reference(rng):
    q = quat_normalize(rng.normal(size=(2, 4)))
    action = np.zeros(18)
    for i in range(2):
        encode_rotation(q[i], action[9 * i:9 * i + 6])
    out = np.zeros((2, 4))
    assert decode_action(action, out) == 0
    same_rotation = np.abs(np.sum(out * q, axis=1))
    assert np.allclose(same_rotation, 1.0)
    assert np.allclose(quat_to_mat(out), quat_to_mat(q))


def test_quat_mul_composes_yaws():
    assert np.allclose(quat_mul(yaw_quat(0.3), yaw_quat(0.4)), yaw_quat(0.7))
