"""Operational-space control of the two flanges over 13 joints (torso + 2 x 6).

    tau = -J^T Lambda (u + K_x f_ext + Jbar^T u_null) + u_null + D + b

with Lambda = (J M^-1 J^T)^+ (pseudo-inverse by eigen-decomposition), the dynamically
consistent inverse Jbar = M^-1 J^T Lambda, the task term u = kp * k_axis * e_sat (pose error,
current minus target, saturated so that the nominal speed stays below the velocity limits),
admittance on the measured world-frame wrench, joint damping D = -kv M qd on the arm joints,
b = gravity + Coriolis, and u_null = -kn M qd filtered into the null space by
(I - J^T Jbar^T). The torso has no target: the redundancy shares the task force between it
and the arms (ref §2.3-2.6). Runs once per control step; the torques are held for the substeps.
"""
from __future__ import annotations

import mujoco
import numpy as np

from bimanual.config import ControllerConfig
from bimanual.sim import Simulation


class OperationalSpaceController:
    def __init__(self, sim: Simulation, cfg: ControllerConfig):
        self.sim = sim
        self.cfg = cfg
        nv = sim.model.nv
        self._jacp = np.zeros((3, nv))
        self._jacr = np.zeros((3, nv))
        self._full_m = np.zeros((nv, nv))
        self._J = np.zeros((12, 13))
        self._err = np.zeros(12)
        self._qerr = np.zeros(4)
        self._qtmp = np.zeros(4)
        self._rv = np.zeros(3)
        k = np.asarray(cfg.axis_stiffness, dtype=float)
        self._gain = np.concatenate([cfg.kp * k, np.full(3, cfg.ko)] * 2)
        self._max_pos_err = cfg.max_lin_vel * cfg.kv / cfg.kp
        self._max_rot_err = cfg.max_ang_vel * cfg.kv / cfg.ko
        self._arm_mask = np.ones(13)
        self._arm_mask[0] = 0.0  # the torso gets no joint damping of its own (ref §2.4)
        self._ix = np.ix_(sim.dofs, sim.dofs)

    def pose_error(self, target_pos: np.ndarray, target_quat: np.ndarray) -> np.ndarray:
        """(12,) saturated [pos, rot] error per arm, current minus target, world frame."""
        d = self.sim.data
        err = self._err
        for i, body in enumerate(self.sim.flange_bodies):
            ep = d.xpos[body] - target_pos[i]
            n = np.sqrt(ep @ ep)
            if n > self._max_pos_err:
                ep *= self._max_pos_err / n
            mujoco.mju_negQuat(self._qtmp, target_quat[i])
            mujoco.mju_mulQuat(self._qerr, d.xquat[body], self._qtmp)
            mujoco.mju_quat2Vel(self._rv, self._qerr, 1.0)
            n = np.sqrt(self._rv @ self._rv)
            if n > self._max_rot_err:
                self._rv *= self._max_rot_err / n
            err[6 * i:6 * i + 3] = ep
            err[6 * i + 3:6 * i + 6] = self._rv
        return err

    def compute(self, target_pos: np.ndarray, target_quat: np.ndarray,
                wrench: np.ndarray | None = None) -> np.ndarray:
        """Torques (13,) for the flange targets (2, 3) and (2, 4); writes them into ctrl."""
        sim, cfg = self.sim, self.cfg
        m, d = sim.model, sim.data
        J = self._J
        for i, body in enumerate(sim.flange_bodies):
            mujoco.mj_jacBody(m, d, self._jacp, self._jacr, body)
            J[6 * i:6 * i + 3] = self._jacp[:, sim.dofs]
            J[6 * i + 3:6 * i + 6] = self._jacr[:, sim.dofs]
        mujoco.mj_fullM(m, d, self._full_m)
        M = self._full_m[self._ix]
        qd = d.qvel[sim.dofs]
        Mqd = M @ qd
        minv_jt = np.linalg.solve(M, J.T)  # M^-1 J^T (13 x 12)
        a = J @ minv_jt
        w, v = np.linalg.eigh(a)
        inv_w = np.where(w > cfg.singular_eps, 1.0 / np.maximum(w, cfg.singular_eps), 0.0)
        lam = (v * inv_w) @ v.T  # Lambda = (J M^-1 J^T)^+
        u = self._gain * self.pose_error(target_pos, target_quat)
        if wrench is None:
            wrench = sim.wrench_world()
        u_null = -cfg.nullspace_damping * Mqd
        f = u + cfg.admittance_gain * wrench.reshape(12) + minv_jt.T @ u_null
        tau = (-J.T @ (lam @ f) + u_null - cfg.joint_damping * self._arm_mask * Mqd
               + d.qfrc_bias[sim.dofs])
        d.ctrl[sim.actuators] = tau
        return tau
