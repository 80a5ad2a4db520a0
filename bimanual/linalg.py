"""The simulation path's small linear algebra, computed the same way on every CPU.

numpy hands `@`, `np.dot`, `np.vecdot` and vector `np.linalg.norm` to OpenBLAS and
`np.linalg.eigh` to its LAPACK; OpenBLAS picks its kernels by CPU (or by
`OPENBLAS_CORETYPE`, which some machines must set), and their sums come out in another order
on another core type. Everything the scene, controller, task and expert multiply goes through
here instead: `np.einsum` without path optimisation runs numpy's own sum-of-products loops
(compiled for numpy's baseline, never dispatched by CPU, no BLAS), 3x3 rotations are written
out, and the symmetric eigen-decomposition is a cyclic Jacobi in plain numpy. (The
controller's J M^-1 J^T comes from MuJoCo's own `mju_mulMatMatT`, per simulation.) The sizes are tiny (3x3 rotations,
12x13 Jacobians), so this costs little (`make bench` measures the env against the old path).
`tests/test_linalg.py` checks that an expert episode reaches no BLAS or LAPACK symbol.
"""
from __future__ import annotations

import numpy as np


def matvec(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a @ x for stacks of matrices (..., i, j) and vectors (..., j)."""
    return np.einsum("...ij,...j->...i", a, x)


def vecmat(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    """x @ m for vectors (..., i) and one matrix (i, j): a linear map applied to a batch."""
    return np.einsum("...i,ij->...j", x, m)


def rotate(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """r @ v for 3x3 matrices (..., 3, 3) and 3-vectors (..., 3), broadcasting: three
    products and two sums written out, cheaper than einsum at this size."""
    return (r[..., :, 0] * v[..., 0:1] + r[..., :, 1] * v[..., 1:2]) + r[..., :, 2] * v[..., 2:3]


def vecdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products over the last axis (broadcasting)."""
    return np.einsum("...i,...i->...", a, b)


def norm(x: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """Euclidean norms over the last axis."""
    x = np.asarray(x, dtype=float)
    out = np.sqrt(vecdot(x, x))
    return out[..., None] if keepdims else out


def eigh(a: np.ndarray, sweeps: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and eigenvectors (columns) of one symmetric matrix, by cyclic
    Jacobi rotations (exact to rounding for the small, rare singular-case matrices of the
    controller; LAPACK's result differs by CPU)."""
    a = np.array(a, dtype=float)
    n = len(a)
    v = np.eye(n)
    scale = max(float(np.abs(a).max()), 1e-300)
    for _ in range(sweeps):
        off = np.abs(a[np.triu_indices(n, 1)]).max() if n > 1 else 0.0
        if off <= 1e-15 * scale:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                if abs(apq) <= 1e-300:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = np.copysign(1.0, theta) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                ap, aq = a[:, p].copy(), a[:, q].copy()
                a[:, p], a[:, q] = c * ap - s * aq, s * ap + c * aq
                ap, aq = a[p, :].copy(), a[q, :].copy()
                a[p, :], a[q, :] = c * ap - s * aq, s * ap + c * aq
                vp, vq = v[:, p].copy(), v[:, q].copy()
                v[:, p], v[:, q] = c * vp - s * vq, s * vp + c * vq
    w = np.diag(a).copy()
    order = np.argsort(w, kind="stable")
    return w[order], v[:, order]
