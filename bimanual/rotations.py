"""Quaternions (w, x, y, z) and the 6-D rotation encoding (Zhou et al. 2019).

6-D encoding of a rotation R = its first two columns, flattened row-major:
[R00, R01, R10, R11, R20, R21]; the identity is [1, 0, 0, 1, 0, 0] (`IDENTITY_6D`).
- `encode_6d(quat)`: unit quaternion -> R (MuJoCo's formula) -> those six numbers.
- `decode_6d(six) -> (R, valid)`: Gram-Schmidt back to a rotation matrix, x = a1 / |a1|,
  y = (a2 - (x . a2) x) / |...|, z = x cross y, R = [x y z]. A (near) all-zero first column
  (|a1| < 1e-9), or a second column parallel to it, defines no rotation: R is the identity and
  `valid` False, so callers count it (never a random rotation). Any scale or skew of a valid
  encoding decodes to the same rotation.
- `matrix_rotvec(R)`: axis * angle of rotation matrices (the controller's rotation error).
All functions here are vectorised over leading batch dimensions: the batched environment
decodes every simulation's action in one call.
"""
from __future__ import annotations

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
import mujoco
import numpy as np

from bimanual import linalg

IDENTITY_6D = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])
_EYE = np.eye(3)
# the cross product as a bilinear form: (x outer y).reshape(9) times _CROSS = x cross y
_CROSS = np.zeros((9, 3))
for _k, (_i, _j) in enumerate(((1, 2), (2, 0), (0, 1))):
    _CROSS[3 * _i + _j, _k], _CROSS[3 * _j + _i, _k] = 1.0, -1.0
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
# R (row-major 9) -> (skew vector (R21 - R12, R02 - R20, R10 - R01) / 2, trace)
_SKEW_TRACE = np.zeros((9, 4))
for _k, (_i, _j) in enumerate(((7, 5), (2, 6), (3, 1))):
    _SKEW_TRACE[_i, _k], _SKEW_TRACE[_j, _k] = 0.5, -0.5
_SKEW_TRACE[[0, 4, 8], 3] = 1.0


def _bilinear(terms: dict[int, list[tuple[int, int, float]]], n_out: int) -> np.ndarray:
    """(16, n_out) matrix M with (a outer b).reshape(16) times M = the given bilinear forms."""
    m = np.zeros((16, n_out))
    for out, entries in terms.items():
        for i, j, c in entries:
            m[4 * i + j, out] += c
    return m


# Hamilton product and the quaternion -> first two matrix columns map as bilinear forms: one
# outer product and one small linear map per call, whatever the batch (the hot path of every step)
_QUAT_MUL = _bilinear({
    0: [(0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, -1)],
    1: [(0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, -1)],
    2: [(0, 2, 1), (1, 3, -1), (2, 0, 1), (3, 1, 1)],
    3: [(0, 3, 1), (1, 2, 1), (2, 1, -1), (3, 0, 1)]}, 4)
_ENCODE_6D = _bilinear({  # MuJoCo's quat2Mat: R00 = ww + xx - yy - zz, R01 = 2 (xy - wz), ...
    0: [(0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 3, -1)],
    1: [(1, 2, 1), (2, 1, 1), (0, 3, -1), (3, 0, -1)],
    2: [(1, 2, 1), (2, 1, 1), (0, 3, 1), (3, 0, 1)],
    3: [(0, 0, 1), (1, 1, -1), (2, 2, 1), (3, 3, -1)],
    4: [(1, 3, 1), (3, 1, 1), (0, 2, -1), (2, 0, -1)],
    5: [(2, 3, 1), (3, 2, 1), (0, 1, 1), (1, 0, 1)]}, 6)


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = a[..., :, None] * b[..., None, :]
    return out.reshape(out.shape[:-2] + (16,))


def encode_6d(quat: np.ndarray) -> np.ndarray:
    """6-D encodings (..., 6) of unit quaternions (..., 4)."""
    q = np.asarray(quat, dtype=float)
    return linalg.vecmat(_outer(q, q), _ENCODE_6D)


def decode_6d(six: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gram-Schmidt: 6-D encodings (..., 6) -> (rotation matrices (..., 3, 3), valid (...));
    an encoding that defines no rotation gives the identity and valid False."""
    six = np.asarray(six, dtype=float)
    a1, a2 = six[..., 0::2], six[..., 1::2]  # first and second column
    n1 = linalg.norm(a1, keepdims=True)
    x = a1 / np.maximum(n1, 1e-300)
    y = a2 - linalg.vecdot(x, a2)[..., None] * x
    n2 = linalg.norm(y, keepdims=True)
    y /= np.maximum(n2, 1e-300)
    xy = x[..., :, None] * y[..., None, :]
    z = linalg.vecmat(xy.reshape(xy.shape[:-2] + (9,)), _CROSS)  # x cross y
    R = np.stack([x, y, z], axis=-1)
    valid = ((n1 >= 1e-9) & (n2 >= 1e-9))[..., 0]
    if not valid.all():
        R[~valid] = _EYE
    return R, valid


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation matrices (..., 3, 3) (MuJoCo's conversion)."""
    R = np.asarray(R, dtype=float)
    flat = R.reshape(-1, 9)
    out = np.empty((len(flat), 4))
    for i, m in enumerate(flat):
        mujoco.mju_mat2Quat(out[i], np.ascontiguousarray(m))
    return out.reshape(R.shape[:-2] + (4,))


def matrix_rotvec(R: np.ndarray) -> np.ndarray:
    """Axis * angle (..., 3) of rotation matrices, angle in [0, pi]. The skew part gives it
    directly up to 90 degrees; larger rotations (rare: actions are small deltas) go through
    the quaternion, where the axis stays well defined up to pi."""
    R = np.asarray(R, dtype=float)
    st = linalg.vecmat(R.reshape(R.shape[:-2] + (9,)), _SKEW_TRACE)  # sin * axis (3), trace
    skew, cos = st[..., :3], 0.5 * (st[..., 3] - 1.0)
    sin = linalg.norm(skew)
    out = skew * (np.arctan2(sin, cos) / np.maximum(sin, 1e-300))[..., None]
    large = cos < 0
    if large.any():
        out[large] = quat_to_rotvec(matrix_to_quat(R[large]))
    return out


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a * b of (..., 4) quaternions (broadcasting)."""
    return linalg.vecmat(_outer(np.asarray(a, dtype=float), np.asarray(b, dtype=float)), _QUAT_MUL)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q) * _CONJ


def quat_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / linalg.norm(q, keepdims=True)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(quat_normalize(q), -1, 0)
    m = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return m.reshape(m.shape[:-1] + (3, 3))


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Axis * angle of a unit quaternion, angle in [0, pi] (shortest way)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = linalg.norm(v, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 2.0)
    return v * scale


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    angle = linalg.norm(r, keepdims=True)
    half = angle / 2
    k = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-12), 0.5)
    return np.concatenate([np.cos(half), r * k], axis=-1)


def euler_to_quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Static sxyz Euler angles: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(np.asarray(roll) / 2), np.sin(np.asarray(roll) / 2)
    cp, sp = np.cos(np.asarray(pitch) / 2), np.sin(np.asarray(pitch) / 2)
    cy, sy = np.cos(np.asarray(yaw) / 2), np.sin(np.asarray(yaw) / 2)
    return np.stack([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ], axis=-1)


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return linalg.matvec(quat_to_mat(q), v)
