"""The four-peg insertion task: action -> targets -> OSC, observation, reward, success, status.

`QuadInsert` is the task logic on one simulation, written for speed (it is the hot path of
every rollout). `QuadInsertTask` exposes the same logic as a dm_control composer `Task`
(observables, reward, termination) for users of the dm_control ecosystem; the TorchRL
adapter (`bimanual.env`) drives `QuadInsert` directly, without composer's per-step overhead.

Observation (36 = 2 x 18, left arm first), per arm: 6-D rotation of q_goal * q^-1, goal minus
flange position, cube root of (pin point - hole point), EWMA of world force and torque.
Action (18), per arm: 6-D delta rotation, then a velocity (m/s); the targets are the measured
pose advanced by the delta rotation and by dt * velocity. The 6-D conversions are
`bimanual.rotations.encode_6d` / `decode_6d`; a rotation that decodes to nothing becomes the
identity and is counted in `invalid_rotations`.

Success: every pin point within tol_xy (per axis) and tol_z of its hole point, tested on the
true state after every control step; once reached it holds for the rest of the episode.
Status (`QuadInsert.status(horizon)`, the one rule both adapters end episodes by):
terminated = success or unstable (the physics diverged); truncated = t >= horizon and not
terminated. How the expert moves between its phases is the expert's business
(`bimanual.expert`): the task only reports the state.
"""
from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable

from bimanual.config import EnvConfig
from bimanual.controller import OperationalSpaceController
from bimanual.course import OriginalDemo
from bimanual.noise import NoiseModel
from bimanual.rotations import decode_6d, encode_6d
from bimanual.scene import Scene
from bimanual.sim import Simulation

OBS_DIM, ACT_DIM = 36, 18
_VEL_IDX = np.array([6, 7, 8, 15, 16, 17])


class Status(NamedTuple):
    """Where an episode stands after a control step (fields in the env's flag order)."""

    terminated: bool  # success or unstable: the episode ends, nothing to bootstrap
    truncated: bool  # the horizon came first
    success: bool
    unstable: bool


class QuadInsert:
    """Episode logic on one `Simulation`. Not thread-safe; one instance per simulation."""

    def __init__(self, sim: Simulation, cfg: EnvConfig, rng: np.random.Generator):
        self.sim = sim
        self.cfg = cfg
        self.rng = rng
        self.osc = OperationalSpaceController(sim, cfg.controller)
        self.noise = NoiseModel(cfg.noise, rng)
        g = cfg.scene.gripper
        self.grip_force = g.close_force * (cfg.noise.strong_grip_factor if cfg.noise.strong_grip
                                           else 1.0)
        s = cfg.task.success
        self._pin_local = np.array([[x, y, s.seated_dz] for x, y in s.points])
        self._hole_local = np.array([[x, y, 0.0] for x, y in s.points])
        self.demo: OriginalDemo | None = None
        self.t = 0
        self.ewma = np.zeros((2, 6))
        self.success = False
        self.unstable = False
        self.invalid_rotations = 0
        self._tq = np.zeros((2, 4))
        self._dq = np.zeros((2, 4))
        self._obs = np.zeros(OBS_DIM)
        self._tmpq = np.zeros(4)
        self._q = np.zeros(4)
        self._terms = np.zeros((2, 6))
        r = cfg.task.reward
        self._scales = np.array([r.pos_scale] * 3 + [r.quat_scale] * 3)
        # the reward's minimum per step: every exp term 0, both arms' time penalty
        self.worst_step_reward = -2.0 * r.time_penalty

    # ---------------------------------------------------------------------------- episode
    def reset(self, demo: OriginalDemo) -> np.ndarray:
        if demo.grasp_state is None:
            raise ValueError(f"original demo (seed {demo.seed}) has no saved post-grasp state; "
                             "build its start state with bimanual.demos before using it")
        self.demo = demo
        self.sim.set_state(demo.grasp_state)
        self.t = 0
        self.success = False
        self.unstable = False
        self.noise.new_episode()
        self._refresh()
        self.ewma = self.noise.wrench(self._wrench)
        return self.observe()

    def _refresh(self) -> None:
        """Read what several consumers need once per physics step: wrench and key points."""
        self._wrench = self.sim.wrench_world()
        self._pins, self._holes = self.key_points()

    def step(self, action: np.ndarray) -> None:
        """One control step of an 18-D action (validated by the caller)."""
        self.command(action)
        self.sim.step()
        self.after_physics()

    def command(self, action: np.ndarray) -> None:
        """Decode the action into flange targets and write the OSC torques (held for the
        substeps): targets = measured pose advanced by the delta rotation and dt * velocity."""
        a, dq = action.tolist(), self._dq
        for i in range(2):
            if not decode_6d(a[9 * i:9 * i + 6], dq[i]):
                self.invalid_rotations += 1
        self.command_targets(dq, action[_VEL_IDX].reshape(2, 3))

    def command_targets(self, dquat: np.ndarray, velocity: np.ndarray) -> None:
        sim = self.sim
        d = sim.data
        fb = sim.flange_bodies
        tp = d.xpos[fb] + sim.control_dt * velocity
        for i in range(2):
            mujoco.mju_mulQuat(self._tq[i], dquat[i], d.xquat[fb[i]])
        self.osc.compute(tp, self._tq, self._wrench)
        sim.set_gripper_force(self.grip_force)

    def after_physics(self) -> None:
        """After the substeps: count the step, then read the new state once (wrench, key points,
        force EWMA, success). A step that diverged only marks the task unstable."""
        self.t += 1
        if self.sim.is_unstable():
            self.unstable = True
            return
        self._refresh()
        a = self.cfg.task.ewma_alpha
        self.ewma += a * (self.noise.wrench(self._wrench) - self.ewma)
        self._update_success()

    def _update_success(self) -> None:
        """Success is reached by an insertion and kept for the rest of the episode."""
        if self.inserted():
            self.success = True

    def status(self, horizon: int) -> Status:
        """The episode's status after the last control step, for an episode of `horizon` steps."""
        done = self.success or self.unstable
        return Status(done, self.t >= horizon and not done, self.success, self.unstable)

    # ------------------------------------------------------------------------ features
    def key_points(self):
        """(pin points (2, 3), hole points (2, 3)) in the world frame, true state."""
        d = self.sim.data
        pegs = self.sim.peg_body
        obj = self.sim.object_body
        pins = d.xpos[pegs] + self._pin_local @ d.xmat[pegs].reshape(3, 3).T
        holes = d.xpos[obj] + self._hole_local @ d.xmat[obj].reshape(3, 3).T
        return pins, holes

    def inserted(self) -> bool:
        """Every pin point within tol_xy (per axis) and tol_z of its hole point, true state."""
        s = self.cfg.task.success
        e = np.abs(self._pins - self._holes)
        return bool((e[:, :2] < s.tol_xy).all() and (e[:, 2] < s.tol_z).all())

    def observe(self) -> np.ndarray:
        sim = self.sim
        obs = self._obs
        pos, quat = self.noise.flange(sim.data.xpos[sim.flange_bodies], sim.data.xquat[sim.flange_bodies])
        gp, gq = self.demo.goal_pos, self.demo.goal_quat
        peg = self.noise.peg_features(np.cbrt(self._pins - self._holes))
        q = np.empty(4)
        for i in range(2):
            o = 18 * i
            mujoco.mju_negQuat(self._tmpq, quat[i])
            mujoco.mju_mulQuat(q, gq[i], self._tmpq)
            encode_6d(q, obs[o:o + 6])
            obs[o + 6:o + 9] = gp[i] - pos[i]
            obs[o + 9:o + 12] = peg[i]
            obs[o + 12:o + 18] = self.ewma[i]
        return obs.copy()

    def reward(self) -> float:
        """Per arm: mean of exp(-s_p dx_i^2) and exp(-s_q v_j^2) minus the time penalty; summed
        over arms, plus the bonus on success (paper eq. R(s, t), ref §4.7)."""
        r = self.cfg.task.reward
        d = self.sim.data
        ref_p, ref_q = self.demo.reference(self.t)
        q = self._q
        terms = self._terms
        for i, b in enumerate(self.sim.flange_bodies):
            mujoco.mju_negQuat(self._tmpq, d.xquat[b])
            mujoco.mju_mulQuat(q, ref_q[i], self._tmpq)
            terms[i, :3] = d.xpos[b] - ref_p[i]
            terms[i, 3:] = q[1:]
        shaped = np.exp(-self._scales * terms * terms).sum() / 6.0 - 2 * r.time_penalty
        return float(shaped + (r.success_bonus if self.success else 0.0))


class QuadInsertTask(composer.Task):
    """The same task as a dm_control composer Task (`composer.Environment(task)` works).

    Episodes end by `QuadInsert.status`: discount 0 when terminated (success or divergence),
    1 when only truncated at the horizon."""

    def __init__(self, cfg: EnvConfig, demos: list[OriginalDemo], horizon: int | None = None):
        self._cfg = cfg
        self._demos = demos
        self._scene = Scene(cfg.scene)
        self._horizon = horizon or cfg.task.eval_horizon
        self._logic: QuadInsert | None = None
        self.set_timesteps(control_timestep=cfg.scene.physics.timestep * cfg.scene.physics.n_substeps,
                           physics_timestep=cfg.scene.physics.timestep)
        self._obs = observable.Generic(
            lambda physics: self._logic.observe() if self._logic else np.zeros(OBS_DIM))
        self._obs.enabled = True

    @property
    def root_entity(self):
        return self._scene.arena

    @property
    def task_observables(self):
        return {"observation": self._obs}

    def action_spec(self, physics):
        from dm_env import specs
        return specs.BoundedArray((ACT_DIM,), np.float64, -100.0, 100.0, name="action")

    def _ensure_logic(self, physics, random_state):
        if self._logic is None or self._logic.sim.physics is not physics:
            sim = Simulation(self._cfg.scene, self._scene, physics=physics)
            self._logic = QuadInsert(sim, self._cfg, np.random.default_rng(random_state.randint(2**31)))

    def initialize_episode(self, physics, random_state):
        self._ensure_logic(physics, random_state)
        self._logic.reset(self._demos[random_state.randint(len(self._demos))])

    def before_step(self, physics, action, random_state):
        self._logic.command(np.asarray(action, dtype=float))

    def after_step(self, physics, random_state):
        self._logic.after_physics()

    def get_reward(self, physics):
        return self._logic.reward()

    def should_terminate_episode(self, physics):
        st = self._logic.status(self._horizon)
        return st.terminated or st.truncated

    def get_discount(self, physics):
        return 0.0 if self._logic.status(self._horizon).terminated else 1.0
