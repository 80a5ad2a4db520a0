"""6-D rotations and quaternion helpers, against hand computations."""
import math

import numpy as np

from bimanual.rotations import (IDENTITY_6D, decode_6d, encode_6d, matrix_rotvec, matrix_to_quat,
                                quat_mul, quat_normalize, quat_to_mat, quat_to_rotvec,
                                rotvec_to_quat, yaw_quat)


def _encode(q):
    return encode_6d(np.asarray(q, dtype=float))


def _decode(six):
    R, ok = decode_6d(np.asarray(six, dtype=float))
    return matrix_to_quat(R), bool(ok)


def test_identity_and_a_yaw_by_hand():
    assert np.allclose(_encode(np.array([1.0, 0, 0, 0])), IDENTITY_6D)
    # yaw 90 deg: columns (0, 1, 0) and (-1, 0, 0) -> row-major [R00, R01, R10, R11, R20, R21]
    assert np.allclose(_encode(yaw_quat(math.pi / 2)), [0, -1, 1, 0, 0, 0], atol=1e-12)
    # the encoding is the first two columns of the rotation matrix
    q = quat_normalize(np.array([0.3, -0.5, 0.2, 0.7]))
    assert np.allclose(_encode(q), quat_to_mat(q)[:, :2].reshape(6), atol=1e-12)


def test_round_trip_and_gram_schmidt(rng):
    q = quat_normalize(rng.normal(size=(500, 4)))
    for qi in q:
        back, ok = _decode(_encode(qi))
        assert ok and np.allclose(np.linalg.norm(back), 1.0)
        assert np.allclose(quat_to_mat(back), quat_to_mat(qi), atol=1e-12)  # same rotation
        assert np.isclose(abs(back @ qi), 1.0)  # same quaternion up to sign
    # a scaled, skewed 6-D vector decodes to the Gram-Schmidt rotation: the same one
    x = _encode(q[0]).reshape(3, 2)
    skew = np.stack([3.0 * x[:, 0], 0.5 * x[:, 1] + 0.7 * x[:, 0]], axis=1).reshape(6)
    back, ok = _decode(skew)
    assert ok and np.allclose(quat_to_mat(back), quat_to_mat(q[0]), atol=1e-12)
    # a batch decodes each row exactly as alone
    R, ok = decode_6d(encode_6d(q))
    assert ok.all() and np.array_equal(R[7], decode_6d(encode_6d(q[7]))[0])


def test_matrix_rotvec_small_and_large_angles(rng):
    # up to 90 degrees from the skew part, beyond through the quaternion; both agree with
    # the quaternion's own axis-angle, up to pi
    axes = quat_normalize(rng.normal(size=(200, 3)))
    angles = rng.uniform(0.0, np.pi, 200)
    angles[:3] = [0.0, 1e-9, np.pi - 1e-7]
    rv = axes * angles[:, None]
    q = rotvec_to_quat(rv)
    got = matrix_rotvec(quat_to_mat(q))
    assert np.allclose(got, quat_to_rotvec(q), atol=1e-7)


def test_zero_6d_is_identity_and_flagged():
    q, ok = _decode(np.zeros(6))
    assert not ok and np.array_equal(q, [1, 0, 0, 0])
    # a second column parallel to the first defines no rotation either
    q, ok = _decode([1.0, 2.0, 0.0, 0.0, 0.0, 0.0])
    assert not ok and np.array_equal(q, [1, 0, 0, 0])


def test_task_counts_invalid_rotations(cfg):
    from bimanual.sim import Simulation
    from bimanual.task import QuadInsert

    task = QuadInsert(Simulation(cfg.scene), cfg, np.random.default_rng(0))
    task.sim.set_state(task.sim.initial_state)
    task._refresh()
    action = np.zeros(18)
    action[9:15] = IDENTITY_6D  # left all-zero, right the identity
    task.command(action)
    # the invalid one is counted and commands no rotation, like the identity beside it
    err = task.batch.last_error[0].reshape(2, 2, 3)
    assert task.invalid_rotations == 1 and np.array_equal(err[:, 1], np.zeros((2, 3)))


def test_quat_mul_composes_yaws():
    assert np.allclose(quat_mul(yaw_quat(0.3), yaw_quat(0.4)), yaw_quat(0.7))
