"""The compiled scene and fast, index-based access to the quantities the task needs.

dm_control's named indexing is convenient but costs microseconds per lookup; the hot path
(controller, observation) reads MjData arrays through indices resolved once here.
"""
from __future__ import annotations

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
import mujoco
import numpy as np
from dm_control import mjcf

from bimanual import linalg
from bimanual.config import SceneConfig
from bimanual.scene import ARMS, Scene

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


class Simulation:
    def __init__(self, cfg: SceneConfig, scene: Scene | None = None, physics=None):
        self.cfg = cfg
        self.scene = scene or Scene(cfg)
        self.physics = physics or mjcf.Physics.from_mjcf_model(self.scene.arena.mjcf_model)
        self.model: mujoco.MjModel = self.physics.model.ptr
        self.data: mujoco.MjData = self.physics.data.ptr
        bind = self.physics.bind
        robot = self.scene.robot
        # 13 controlled joints: torso, then each arm in ARMS order (left first)
        joints = [robot.torso_joint] + robot.arm_joints["left"] + robot.arm_joints["right"]
        self.dofs = np.array([int(bind(j).dofadr) for j in joints])
        self.qpos_idx = np.array([int(bind(j).qposadr) for j in joints])
        actuators = ([robot.torso_actuator] + robot.arm_actuators["left"]
                     + robot.arm_actuators["right"])
        self.actuators = np.array([bind(a).element_id for a in actuators])
        self.gripper_actuators = np.array(
            [bind(robot.grippers[s].actuator).element_id for s in ARMS])
        self.flange_bodies = [bind(robot.flanges[s]).element_id for s in ARMS]
        self.ft_sites = [bind(robot.grippers[s].ft_site).element_id for s in ARMS]
        fs = [bind(robot.grippers[s].force_sensor).element_id for s in ARMS]
        ts = [bind(robot.grippers[s].torque_sensor).element_id for s in ARMS]
        self.force_adr = [self.model.sensor_adr[i] for i in fs]
        self.torque_adr = [self.model.sensor_adr[i] for i in ts]
        holes = self.scene.holes
        self.object_joint = self.scene.hole_joint
        self.object_qpos = int(bind(self.object_joint).qposadr)
        self.object_dof = int(bind(self.object_joint).dofadr)
        self.object_body = bind(holes.body).element_id
        self.peg_body = bind(self.scene.pegs.body).element_id
        self.pad_geoms = {s: [bind(g).element_id for g in robot.grippers[s].pads] for s in ARMS}
        self.handle_geoms = {s: bind(holes.handles[s]).element_id for s in ARMS}
        self.finger_qpos = {s: [int(bind(j).qposadr) for j in robot.grippers[s].fingers]
                            for s in ARMS}
        self.state_size = mujoco.mj_stateSize(self.model, STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)
        self.initial_state = self.get_state()

    # ------------------------------------------------------------------------------ state
    def get_state(self) -> np.ndarray:
        state = np.empty(self.state_size)
        mujoco.mj_getState(self.model, self.data, state, STATE_SPEC)
        return state

    def set_state(self, state: np.ndarray) -> None:
        """Restore a saved state exactly (time, qpos, qvel, act, warm start, ctrl) and forward."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_setState(self.model, self.data, np.asarray(state, dtype=float), STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)

    def step(self, n: int | None = None) -> None:
        mujoco.mj_step(self.model, self.data, n or self.cfg.physics.n_substeps)

    @property
    def control_dt(self) -> float:
        return self.cfg.physics.timestep * self.cfg.physics.n_substeps

    # ------------------------------------------------------------------------------ reads
    def flange_pos(self) -> np.ndarray:
        return self.data.xpos[self.flange_bodies].copy()

    def flange_quat(self) -> np.ndarray:
        return self.data.xquat[self.flange_bodies].copy()

    def object_pose(self):
        q = self.data.qpos[self.object_qpos:self.object_qpos + 7]
        return q[:3].copy(), q[3:].copy()

    def peg_pose(self):
        return self.data.xpos[self.peg_body].copy(), self.data.xquat[self.peg_body].copy()

    def wrench_world(self) -> np.ndarray:
        """(2, 6) force and torque at each flange, rotated into the world frame (left first)."""
        out = np.empty((2, 6))
        sd = self.data.sensordata
        for i, site in enumerate(self.ft_sites):
            r = self.data.site_xmat[site].reshape(3, 3)
            fa, ta = self.force_adr[i], self.torque_adr[i]
            out[i, :3] = linalg.rotate(r, sd[fa:fa + 3])
            out[i, 3:] = linalg.rotate(r, sd[ta:ta + 3])
        return out

    def set_gripper_force(self, force: float) -> None:
        self.data.ctrl[self.gripper_actuators] = force

    _DIVERGENCE = np.array([int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                                             mujoco.mjtWarning.mjWARN_BADQVEL,
                                             mujoco.mjtWarning.mjWARN_BADQPOS)])

    @classmethod
    def diverged(cls, warning_counts: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """MuJoCo flagged a bad state since the last restore (it then resets the data itself)
        or a velocity is not finite; vectorised over leading axes (a batch of simulations)."""
        return ((warning_counts[..., cls._DIVERGENCE].max(-1) > 0)
                | ~np.isfinite(np.add.reduce(qvel, -1)))  # NaN or inf anywhere shows in the sum

    def is_unstable(self) -> bool:
        return bool(self.diverged(self.data.warning.number, self.data.qvel))
