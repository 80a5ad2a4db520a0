"""Operational-space control of the two flanges over 13 joints (torso + 2 x 6).

    tau = -J^T Lambda (u + K_x f_ext + Jbar^T u_null) + u_null + D + b

with Lambda = (J M^-1 J^T)^+ (Cholesky, or an eigen pseudo-inverse near singularities), the dynamically
consistent inverse Jbar = M^-1 J^T Lambda, the task term u = kp * k_axis * e_sat (pose error,
current minus target, saturated so that the nominal speed stays below the velocity limits),
admittance on the measured world-frame wrench, joint damping D = -kv M qd on the arm joints,
b = gravity + Coriolis, and u_null = -kn M qd filtered into the null space by
(I - J^T Jbar^T). The torso has no target: the redundancy shares the task force between it
and the arms (ref §2.3-2.6). M^-1 comes from MuJoCo's factorisation of the full inertia (the
13 joints plus the light finger slides coupled to them). Runs once per control step; the
torques are held for the substeps.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from bimanual.config import ControllerConfig
from bimanual.sim import Simulation


class OperationalSpaceController:
    def __init__(self, sim: Simulation, cfg: ControllerConfig):
        self.sim = sim
        self.cfg = cfg
        nv = sim.model.nv
        self._J = np.zeros((12, nv))  # flange Jacobians over all dofs (zero off the 13 joints)
        self._X = np.zeros((12, nv))  # J M^-1 (rows), from MuJoCo's own factorisation of M
        self._A = np.zeros((12, 12))
        self._y = np.zeros(12)
        self._mqd = np.zeros(nv)
        self._u_null = np.zeros(nv)
        self._err = np.zeros(12)
        self._qerr = np.zeros(4)
        self._qtmp = np.zeros(4)
        self._rv = np.zeros(3)
        k = np.asarray(cfg.axis_stiffness, dtype=float)
        self._gain = np.concatenate([cfg.kp * k, np.full(3, cfg.ko)] * 2)
        self._max_pos_err = cfg.max_lin_vel * cfg.kv / cfg.kp
        self._max_rot_err = cfg.max_ang_vel * cfg.kv / cfg.ko
        self._damp = np.full(len(sim.dofs), cfg.joint_damping)
        self._damp[0] = 0.0  # the torso gets no joint damping of its own (ref §2.4)
        self.singular_steps = 0  # control steps that needed the pseudo-inverse

    def pose_error(self, target_pos: np.ndarray, target_quat: np.ndarray) -> np.ndarray:
        """(12,) saturated [pos, rot] error per arm, current minus target, world frame."""
        d = self.sim.data
        err = self._err
        for i, body in enumerate(self.sim.flange_bodies):
            ep = d.xpos[body] - target_pos[i]
            n = math.sqrt(ep @ ep)
            if n > self._max_pos_err:
                ep *= self._max_pos_err / n
            mujoco.mju_negQuat(self._qtmp, target_quat[i])
            mujoco.mju_mulQuat(self._qerr, d.xquat[body], self._qtmp)
            mujoco.mju_quat2Vel(self._rv, self._qerr, 1.0)
            n = math.sqrt(self._rv @ self._rv)
            if n > self._max_rot_err:
                self._rv *= self._max_rot_err / n
            err[6 * i:6 * i + 3] = ep
            err[6 * i + 3:6 * i + 6] = self._rv
        return err

    def _solve_lambda(self, f: np.ndarray) -> np.ndarray:
        """Lambda f = (J M^-1 J^T)^+ f: Cholesky when well conditioned, else eigen pseudo-inverse."""
        A = self._A
        np.matmul(self._J, self._X.T, out=A)
        if mujoco.mju_cholFactor(A, self.cfg.singular_eps) == 12:
            mujoco.mju_cholSolve(self._y, A, f)
            return self._y
        self.singular_steps += 1
        A = self._J @ self._X.T
        w, v = np.linalg.eigh(0.5 * (A + A.T))
        inv_w = np.where(w > self.cfg.singular_eps, 1.0 / np.maximum(w, self.cfg.singular_eps), 0.0)
        return (v * inv_w) @ (v.T @ f)

    def compute(self, target_pos: np.ndarray, target_quat: np.ndarray,
                wrench: np.ndarray | None = None) -> np.ndarray:
        """Torques (13,) for the flange targets (2, 3) and (2, 4); writes them into ctrl."""
        sim, cfg = self.sim, self.cfg
        m, d = sim.model, sim.data
        J, X = self._J, self._X
        for i, body in enumerate(sim.flange_bodies):
            mujoco.mj_jacBody(m, d, J[6 * i:6 * i + 3], J[6 * i + 3:6 * i + 6], body)
        mujoco.mj_solveM(m, d, X, J)
        dofs = sim.dofs
        mujoco.mj_mulM(m, d, self._mqd, d.qvel)
        mqd = self._mqd[dofs]
        u_null = self._u_null
        u_null[dofs] = -cfg.nullspace_damping * mqd
        u = self._gain * self.pose_error(target_pos, target_quat)
        if wrench is None:
            wrench = sim.wrench_world()
        f = u + cfg.admittance_gain * wrench.reshape(12) + X @ u_null
        y = self._solve_lambda(f)
        tau = (u_null[dofs] - (J[:, dofs].T @ y) - self._damp * mqd + d.qfrc_bias[dofs])
        d.ctrl[sim.actuators] = tau
        return tau
