"""Quaternions (w, x, y, z) and the 6-D rotation encoding (Zhou et al. 2019).

6-D encoding of a rotation R = its first two columns, flattened row-major:
[R00, R01, R10, R11, R20, R21]; the identity is [1, 0, 0, 1, 0, 0] (`IDENTITY_6D`).
- `encode_6d(quat, out)`: quaternion -> R (MuJoCo) -> those six numbers.
- `decode_6d(six, out) -> bool`: Gram-Schmidt back to a rotation, x = a1 / |a1|,
  y = (a2 - (x . a2) x) / |...|, z = x cross y, R = [x y z], then R -> unit quaternion (MuJoCo).
  A (near) all-zero first column (|a1| < 1e-9), or a second column parallel to it, defines no
  rotation: `out` becomes the identity and the call returns False, so callers count it (never a
  random rotation). Any scale or skew of a valid encoding decodes to the same rotation.
These two are the only 6-D conversions: scalar on purpose, they run once per arm on every
control step (for two 3-vectors scalar math is several times faster than numpy calls). They
share a module scratch buffer: call them from one thread at a time, like the simulation.

The quaternion helpers below are vectorised: they accept a leading batch shape.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

IDENTITY_6D = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])
_MAT = np.empty(9)  # scratch of encode_6d / decode_6d


def encode_6d(quat: np.ndarray, out: np.ndarray) -> None:
    """6-D encoding of one unit quaternion (4,) into out (6,)."""
    mat = _MAT
    mujoco.mju_quat2Mat(mat, quat)
    out[0], out[1], out[2], out[3], out[4], out[5] = mat[0], mat[1], mat[3], mat[4], mat[6], mat[7]


def decode_6d(six, out: np.ndarray) -> bool:
    """Gram-Schmidt 6-D -> unit quaternion into out (4,); False (and the identity) when the six
    numbers define no rotation. `six`: six floats (a list is fastest, an array works)."""
    r00, r01, r10, r11, r20, r21 = six
    n1 = math.sqrt(r00 * r00 + r10 * r10 + r20 * r20)
    x0, x1, x2 = (r00 / n1, r10 / n1, r20 / n1) if n1 >= 1e-9 else (0.0, 0.0, 0.0)
    dot = x0 * r01 + x1 * r11 + x2 * r21
    y0, y1, y2 = r01 - dot * x0, r11 - dot * x1, r21 - dot * x2
    n2 = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if n1 < 1e-9 or n2 < 1e-9:
        out[:] = IDENTITY_QUAT
        return False
    y0, y1, y2 = y0 / n2, y1 / n2, y2 / n2
    _MAT[:] = (x0, y0, x1 * y2 - x2 * y1,
               x1, y1, x2 * y0 - x0 * y2,
               x2, y2, x0 * y1 - x1 * y0)
    mujoco.mju_mat2Quat(out, _MAT)
    return True


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(np.asarray(a), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b), -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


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
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 2.0)
    return v * scale


def rotvec_to_quat(r: np.ndarray) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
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
    return np.einsum("...ij,...j->...i", quat_to_mat(q), v)
