"""Operational-space control of the two flanges over 13 joints (torso + 2 x 6), for one or a
batch of simulations.

    tau = -J^T Lambda (u + K_x f_ext + Jbar^T u_null) + u_null + D + b

with Lambda = (J M^-1 J^T)^+ (Cholesky, or an eigen pseudo-inverse near singularities), the dynamically
consistent inverse Jbar = M^-1 J^T Lambda, the task term u = kp * k_axis * e_sat (pose error,
current minus target, saturated so that the nominal speed stays below the velocity limits),
admittance on the measured world-frame wrench, joint damping D = -kv M qd on the arm joints,
b = gravity + Coriolis, and u_null = -kn M qd filtered into the null space by
(I - J^T Jbar^T). The torso has no target: the redundancy shares the task force between it
and the arms, as in the authors' reference implementation. M^-1 comes from MuJoCo's
factorisation of the full inertia (the 13 joints plus the light finger slides coupled to
them). Runs once per control step; the torques are held for the substeps.

Batched: per simulation only MuJoCo's own calls run (flange Jacobians, M^-1 J^T, M qd, bias);
the algebra above runs once for the whole batch (`bimanual.linalg`: the same arithmetic on
every CPU, no BLAS), so a batch of n costs far less than n controllers. A single `Simulation` is a batch of one, and
then targets and errors may be given without the batch axis.
"""
from __future__ import annotations

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
import mujoco
import numpy as np

from bimanual import linalg
from bimanual.config import ControllerConfig
from bimanual.rotations import quat_conj, quat_mul
from bimanual.sim import Simulation


def quat_error_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of error quaternions, the shortest way (MuJoCo's quat2Vel)."""
    v = q[..., 1:]
    s = linalg.norm(v)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    angle = np.where(angle > np.pi, angle - 2.0 * np.pi, angle)
    return v * np.where(s > 0, angle / np.maximum(s, 1e-300), 0.0)[..., None]


class OperationalSpaceController:
    def __init__(self, sims: Simulation | list[Simulation], cfg: ControllerConfig):
        self.sims = [sims] if isinstance(sims, Simulation) else list(sims)
        self.cfg = cfg
        sim = self.sims[0]
        n, nv = len(self.sims), sim.model.nv
        self.dofs, self.actuators = sim.dofs, sim.actuators
        self._J = np.zeros((n, 12, nv))  # flange Jacobians over all dofs (zero off the 13 joints)
        self._X = np.zeros((n, 12, nv))  # J M^-1 (rows), from MuJoCo's own factorisation of M
        self._A = np.zeros((n, 12, 12))  # J M^-1 J^T, by MuJoCo per simulation (no BLAS)
        self._mqd = np.zeros((n, nv))
        self._bias = np.zeros((n, nv))
        # per-simulation views the MuJoCo calls write into, made once
        self._jac_views = [[(self._J[i, 6 * k:6 * k + 3], self._J[i, 6 * k + 3:6 * k + 6], b)
                            for k, b in enumerate(sim.flange_bodies)] for i in range(n)]
        # MjData's arrays keep their buffers for the data's lifetime: their views are made once
        act = self.actuators
        contiguous = np.array_equal(act, np.arange(act[0], act[0] + len(act)))
        self._ctrl = [s.data.ctrl[act[0]:act[-1] + 1] if contiguous else None for s in self.sims]
        self._qvel = [s.data.qvel for s in self.sims]
        self._bias_src = [s.data.qfrc_bias for s in self.sims]
        k = np.asarray(cfg.axis_stiffness, dtype=float)
        self._gain = np.concatenate([cfg.kp * k, np.full(3, cfg.ko)] * 2)
        self._max_err = np.array([cfg.max_lin_vel * cfg.kv / cfg.kp,
                                  cfg.max_ang_vel * cfg.kv / cfg.ko])
        self._damp = np.full(len(self.dofs), cfg.joint_damping)
        self._damp[0] = 0.0  # the torso gets no joint damping of its own (as in the reference)
        self.singular_steps = 0  # control steps that needed the pseudo-inverse
        self.rows_all = np.arange(n)

    # ------------------------------------------------------------------------- errors
    def saturate(self, pos_err: np.ndarray, rot_err: np.ndarray) -> np.ndarray:
        """(k, 12) [pos, rot] per arm from (k, 2, 3) errors, each clipped to its maximum norm."""
        e = np.stack([pos_err, rot_err], axis=2)  # (k, arm, pos/rot, xyz)
        norm = linalg.norm(e)
        e *= np.minimum(1.0, self._max_err / np.maximum(norm, 1e-300))[..., None]
        return e.reshape(len(e), 12)

    def pose_error(self, target_pos: np.ndarray, target_quat: np.ndarray,
                   rows: np.ndarray | None = None) -> np.ndarray:
        """Saturated [pos, rot] error per arm, current minus target, world frame: (k, 12) for
        targets (k, 2, 3) and (k, 2, 4) (or (12,) for one simulation's (2, 3) and (2, 4))."""
        single = np.ndim(target_pos) == 2
        rows = self.rows_all if rows is None else rows
        tp = np.reshape(target_pos, (-1, 2, 3))
        tq = np.reshape(target_quat, (-1, 2, 4))
        fb = self.sims[0].flange_bodies
        pos = np.stack([self.sims[i].data.xpos[fb] for i in rows])
        quat = np.stack([self.sims[i].data.xquat[fb] for i in rows])
        err = self.saturate(pos - tp, quat_error_rotvec(quat_mul(quat, quat_conj(tq))))
        return err[0] if single else err

    # ------------------------------------------------------------------------- torques
    def compute(self, target_pos: np.ndarray, target_quat: np.ndarray,
                wrench: np.ndarray | None = None, rows: np.ndarray | None = None) -> np.ndarray:
        """Torques for flange targets; writes them into each simulation's ctrl."""
        rows = self.rows_all if rows is None else rows
        err = self.pose_error(target_pos, target_quat, rows).reshape(-1, 12)
        tau = self.apply(err, None if wrench is None else np.reshape(wrench, (-1, 12)), rows)
        return tau[0] if np.ndim(target_pos) == 2 else tau

    def read(self, i: int) -> None:
        """Simulation i's state-dependent quantities (flange Jacobians, M^-1 J^T, J M^-1 J^T,
        M qd, bias) into the batch buffers. The batched task calls it right after each physics step, while
        that simulation's data is hot in the cache."""
        sim = self.sims[i]
        m, d = sim.model, sim.data
        for jp, jr, body in self._jac_views[i]:
            mujoco.mj_jacBody(m, d, jp, jr, body)
        mujoco.mj_solveM(m, d, self._X[i], self._J[i])
        mujoco.mju_mulMatMatT(self._A[i], self._J[i], self._X[i])
        mujoco.mj_mulM(m, d, self._mqd[i], self._qvel[i])
        np.copyto(self._bias[i], self._bias_src[i])

    def write(self, i: int, tau: np.ndarray) -> None:
        if self._ctrl[i] is not None:
            np.copyto(self._ctrl[i], tau)
        else:
            self.sims[i].data.ctrl[self.actuators] = tau

    def apply(self, err: np.ndarray, wrench: np.ndarray | None, rows: np.ndarray,
              fresh: bool = False, write: bool = True) -> np.ndarray:
        """The torque law for saturated errors (k, 12) of the simulations `rows`, with their
        measured world wrenches (k, 12) (None: read them now); returns torques (k, 13).
        fresh: `read` already ran for this state; write: put the torques into ctrl."""
        cfg, dofs = self.cfg, self.dofs
        if not fresh:
            for i in rows:
                self.read(i)
        sel = slice(None) if len(rows) == len(self.sims) else rows
        J, X, A = self._J[sel], self._X[sel], self._A[sel]
        mqd = self._mqd[sel][:, dofs]
        u_null = np.zeros(self._mqd[sel].shape)
        u_null[:, dofs] = -cfg.nullspace_damping * mqd
        if wrench is None:
            wrench = np.stack([self.sims[i].wrench_world().reshape(12) for i in rows])
        f = self._gain * err + cfg.admittance_gain * wrench + linalg.matvec(X, u_null)
        y = self._solve_lambda(A, f)
        full = u_null - linalg.matvec(J.transpose(0, 2, 1), y) + self._bias[sel]
        tau = full[:, dofs] - self._damp * mqd
        if write:
            for k, i in enumerate(rows):
                self.write(i, tau[k])
        return tau

    def _solve_lambda(self, A: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Lambda f = (J M^-1 J^T)^+ f for a stack (k, 12, 12), (k, 12): MuJoCo's Cholesky per
        matrix (a few microseconds each); a pivot below singular_eps marks a (near) singular
        configuration, which takes the eigen pseudo-inverse instead (`linalg.eigh`: rare)."""
        eps = self.cfg.singular_eps
        y = np.empty_like(f)
        for k in range(len(A)):
            factor = A[k].copy()  # factorised in place
            if mujoco.mju_cholFactor(factor, eps) == 12:
                mujoco.mju_cholSolve(y[k], factor, f[k])
                continue
            self.singular_steps += 1
            w, v = linalg.eigh(0.5 * (A[k] + A[k].T))
            inv_w = np.where(w > eps, 1.0 / np.maximum(w, eps), 0.0)
            y[k] = linalg.matvec(v * inv_w, linalg.matvec(v.T, f[k]))
        return y

