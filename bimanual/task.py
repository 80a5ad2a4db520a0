"""The four-peg insertion task: action -> targets -> OSC, observation, reward, success, status.

`QuadInsertBatch` is the task logic on n simulations at once, written for speed (it is the hot
path of every rollout): per simulation only MuJoCo's own calls run (the controller's
Jacobians, the physics step, copying the state it reads), and the action decoding, controller
algebra, observation, reward and success run once, vectorised, for the whole batch.
`QuadInsert` is one simulation's view of it with scalar fields (a batch of one of its own, or
row i of a shared batch): the expert, the demo generator and the composer `Task` use it.
`QuadInsertTask` exposes the same logic as a dm_control composer `Task` (observables, reward,
termination) for users of the dm_control ecosystem; the TorchRL adapter (`bimanual.env`)
drives `QuadInsertBatch` directly, without composer's per-step overhead.

Observation (36 = 2 x 18, left arm first), per arm: 6-D rotation of q_goal * q^-1, goal minus
flange position, cube root of (pin point - hole point), EWMA of world force and torque.
Action (18), per arm: 6-D delta rotation, then a velocity (m/s); the targets are the measured
pose advanced by the delta rotation and by dt * velocity, so the controller's pose error is
(-dt * velocity, -rotvec(delta)) exactly. The 6-D conversions are `bimanual.rotations`; a
rotation that decodes to nothing becomes the identity and is counted in `invalid_rotations`.

Success: every pin point within tol_xy (per axis) and tol_z of its hole point, tested on the
true state after every control step; once reached it holds for the rest of the episode.
Status (`status(horizon)`, the one rule both adapters end episodes by): terminated = success
or unstable (the physics diverged); truncated = t >= horizon and not terminated. How the
expert moves between its phases is the expert's business (`bimanual.expert`): the task only
reports the state.
"""
from __future__ import annotations

from typing import NamedTuple

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable

from bimanual import linalg
from bimanual.config import EnvConfig
from bimanual.controller import OperationalSpaceController
from bimanual.course import OriginalDemo
from bimanual.noise import NoiseModel
from bimanual.rotations import decode_6d, encode_6d, matrix_rotvec, quat_conj, quat_mul
from bimanual.scene import Scene
from bimanual.sim import Simulation

OBS_DIM, ACT_DIM = 36, 18
# the action's layout, per arm: a 6-D delta rotation, then the flange's velocity (m/s)
ACTION_ROTATION = np.r_[0:6, 9:15]
ACTION_VELOCITY = np.array([6, 7, 8, 15, 16, 17])


class Status(NamedTuple):
    """Where an episode stands after a control step (fields in the env's flag order)."""

    terminated: bool  # success or unstable: the episode ends, nothing to bootstrap
    truncated: bool  # the horizon came first
    success: bool
    unstable: bool


class QuadInsertBatch:
    """Episode logic on n simulations of one scene; `rows` (int arrays) pick the ones a call
    acts on, in order. Not thread-safe."""

    def __init__(self, sims: list[Simulation], cfg: EnvConfig, rngs: list[np.random.Generator]):
        self.sims, self.cfg, self.n = list(sims), cfg, len(sims)
        self.osc = OperationalSpaceController(self.sims, cfg.controller)
        self.noises = [NoiseModel(cfg.noise, rng) for rng in rngs]
        self.noisy_obs = not self.noises[0].obs_off
        g = cfg.scene.gripper
        self.grip_force = g.close_force * (cfg.noise.strong_grip_factor if cfg.noise.strong_grip
                                           else 1.0)
        s = cfg.task.success
        self._tol = np.array([s.tol_xy, s.tol_xy, s.tol_z])  # per axis
        self._pin_local = np.array([[x, y, s.seated_dz] for x, y in s.points])
        self._hole_local = np.array([[x, y, 0.0] for x, y in s.points])
        r = cfg.task.reward
        self._scales = np.array([r.pos_scale] * 3 + [r.quat_scale] * 3)
        # the reward's minimum per step: every exp term 0, both arms' time penalty
        self.worst_step_reward = -2.0 * r.time_penalty
        n, sim = self.n, self.sims[0]
        self.rows_all = np.arange(n)
        self.demos: list[OriginalDemo | None] = [None] * n
        self.t = np.zeros(n, dtype=np.int64)
        self.success = np.zeros(n, dtype=bool)
        self.unstable = np.zeros(n, dtype=bool)
        self.invalid_rotations = np.zeros(n, dtype=np.int64)
        self.ewma = np.zeros((n, 2, 6))
        self.wrench = np.zeros((n, 2, 6))  # measured, world frame
        self.key_points = np.zeros((n, 2, len(s.points), 3))  # pins, holes; true state
        self.pins, self.holes = self.key_points[:, 0], self.key_points[:, 1]  # views
        self.last_error = np.zeros((n, 12))  # the controller's saturated pose error
        self._ref = np.zeros((n, 2, 7))  # reference course row at t, per arm (pos, quat)
        self._goal = np.zeros((n, 2, 7))
        # copies of the MjData arrays the batched code reads, refreshed after every step
        d = sim.data
        self._xpos = np.zeros((n,) + d.xpos.shape)
        self._xquat = np.zeros((n,) + d.xquat.shape)
        self._xmat = np.zeros((n,) + d.xmat.shape)
        self._site_xmat = np.zeros((n,) + d.site_xmat.shape)
        self._sensor = np.zeros((n,) + d.sensordata.shape)
        self._qvel = np.zeros((n,) + d.qvel.shape)
        self._warnings = np.zeros((n,) + d.warning.number.shape, dtype=d.warning.number.dtype)
        self.flange_pos = np.zeros((n, 2, 3))  # true flange poses, world frame
        self.flange_quat = np.zeros((n, 2, 4))
        self._courses: list[np.ndarray | None] = [None] * n  # (T, arm, pos + quat)
        # (batch row, MjData array) pairs, made once: MjData keeps its buffers for its lifetime
        self._copies = [[(self._xpos[i], s.data.xpos), (self._xquat[i], s.data.xquat),
                         (self._xmat[i], s.data.xmat), (self._site_xmat[i], s.data.site_xmat),
                         (self._sensor[i], s.data.sensordata), (self._qvel[i], s.data.qvel),
                         (self._warnings[i], s.data.warning.number)] for i, s in enumerate(sims)]
        self._fb = np.array(sim.flange_bodies)
        self._sites = np.array(sim.ft_sites)
        # sensordata indices (arm, force/torque, xyz); bodies and local points of the key points
        self._ft_idx = np.array([[np.arange(f, f + 3), np.arange(t, t + 3)]
                                 for f, t in zip(sim.force_adr, sim.torque_adr)])
        self._kp_bodies = np.array([sim.peg_body, sim.object_body])
        self._kp_local = np.stack([self._pin_local, self._hole_local])
        self._n_substeps = cfg.scene.physics.n_substeps
        self._dt = sim.control_dt

    def view(self, i: int) -> QuadInsert:
        """Simulation i as a `QuadInsert` (shares this batch's state)."""
        return QuadInsert(batch=self, index=i)

    def _sel(self, rows: np.ndarray):
        """Index for the batch arrays: a slice (no copy) when `rows` is every simulation."""
        return slice(None) if len(rows) == self.n else rows

    # ---------------------------------------------------------------------------- episode
    def reset(self, i: int, demo: OriginalDemo) -> np.ndarray:
        """Start simulation i from a demo's post-grasp state; returns its observation."""
        if demo.grasp_state is None:
            raise ValueError(f"original demo (seed {demo.seed}) has no saved post-grasp state; "
                             "build its start state with bimanual.demos before using it")
        sim = self.sims[i]
        sim.set_state(demo.grasp_state)
        sim.set_gripper_force(self.grip_force)
        self.t[i] = 0
        self.success[i] = self.unstable[i] = False
        self.use_demo(i, demo)
        self.noises[i].new_episode()
        rows = np.array([i])
        self.refresh(rows)
        self.ewma[i] = self.noises[i].wrench(self.wrench[i])
        return self.observe(rows)[0]

    def use_demo(self, i: int, demo: OriginalDemo) -> None:
        """Simulation i follows `demo`'s course (goal and time-indexed reference) from now on."""
        self.demos[i] = demo
        self._courses[i] = course = demo.course.reshape(-1, 2, 7)
        self._goal[i] = course[-2]
        self._ref[i] = course[min(self.t[i], len(course) - 1)]

    def refresh(self, rows: np.ndarray) -> None:
        """Read the simulations' current state (after a step, a reset or an outside edit):
        the MjData copies, then the measured wrench and the key points, once for all rows."""
        for i in rows:
            self._gather(i)
        self._derive(rows)

    def _gather(self, i: int) -> None:
        for dst, src in self._copies[i]:
            np.copyto(dst, src)
        self.osc.read(i)

    def _derive(self, rows: np.ndarray) -> None:
        sel = self._sel(rows)
        rot = self._site_xmat[sel][:, self._sites].reshape(-1, 2, 1, 3, 3)
        local = self._sensor[sel][:, self._ft_idx]  # (k, arm, f/t, 3)
        self.wrench[sel] = linalg.rotate(rot, local).reshape(-1, 2, 6)
        frames = self._xmat[sel][:, self._kp_bodies].reshape(-1, 2, 3, 3)
        self.key_points[sel] = (self._xpos[sel][:, self._kp_bodies, None]
                                + linalg.rotate(frames[:, :, None], self._kp_local))
        self.flange_pos[sel] = self._xpos[sel][:, self._fb]
        self.flange_quat[sel] = self._xquat[sel][:, self._fb]

    def step(self, actions: np.ndarray, rows: np.ndarray) -> None:
        """One control step of 18-D actions (k, 18) (validated by the caller) on `rows`: the
        batched algebra, then one pass over the simulations (torques, physics, reading the
        new state while it is hot in the cache), then the batched features."""
        tau = self.command(actions, rows, write=False)
        for k, i in enumerate(rows):
            sim = self.sims[i]
            self.osc.write(i, tau[k])
            mujoco.mj_step(sim.model, sim.data, self._n_substeps)
            self._read_stepped(i)
        self._after_read(rows)

    def command(self, actions: np.ndarray, rows: np.ndarray, write: bool = True) -> np.ndarray:
        """Decode the actions into pose errors and compute the OSC torques (written into ctrl
        unless write=False; held for the substeps): target = measured pose advanced by the
        delta rotation and dt * velocity."""
        R, valid = decode_6d(actions[:, ACTION_ROTATION].reshape(-1, 2, 6))
        self.invalid_rotations[rows] += (~valid).sum(1)
        vel = actions[:, ACTION_VELOCITY].reshape(-1, 2, 3)
        err = self.osc.saturate(-self._dt * vel, -matrix_rotvec(R))
        sel = self._sel(rows)
        self.last_error[sel] = err
        return self.osc.apply(err, self.wrench[sel].reshape(-1, 12), rows, fresh=True, write=write)

    def after_physics(self, rows: np.ndarray) -> None:
        """After the substeps (run outside `step`): count the step, then read the new state
        once (wrench, key points, force EWMA, success)."""
        for i in rows:
            self._read_stepped(i)
        self._after_read(rows)

    def _read_stepped(self, i: int) -> None:
        self.t[i] += 1
        self._gather(i)
        c = self._courses[i]
        self._ref[i] = c[min(self.t[i], len(c) - 1)]

    def _after_read(self, rows: np.ndarray) -> None:
        """The batched part of reading a step: a step that diverged only marks the simulation
        unstable; the others get their wrench, key points, force EWMA and success."""
        sel = self._sel(rows)
        bad = Simulation.diverged(self._warnings[sel], self._qvel[sel])
        if bad.any():  # MuJoCo flagged a bad state (and reset the data itself)
            self.unstable[rows[bad]] = True
            rows = rows[~bad]
            if not len(rows):
                return
        self._derive(rows)
        sel = self._sel(rows)
        w = self.wrench[sel]
        if self.noisy_obs:
            w = np.stack([self.noises[i].wrench(w[k]) for k, i in enumerate(rows)])
        self.ewma[sel] += self.cfg.task.ewma_alpha * (w - self.ewma[sel])
        self.update_success(rows)

    def update_success(self, rows: np.ndarray) -> None:
        """Success is reached by an insertion and kept for the rest of the episode."""
        self.success[self._sel(rows)] |= self.inserted(rows)

    def status(self, horizon: int, rows: np.ndarray) -> np.ndarray:
        """(k, 4) bool: terminated, truncated, success, unstable (the `Status` fields)."""
        sel = self._sel(rows)
        success, unstable = self.success[sel], self.unstable[sel]
        done = success | unstable
        return np.stack([done, (self.t[sel] >= horizon) & ~done, success, unstable], axis=1)

    # ------------------------------------------------------------------------ features
    def inserted(self, rows: np.ndarray) -> np.ndarray:
        """Every pin point within tol_xy (per axis) and tol_z of its hole point, true state."""
        kp = self.key_points[self._sel(rows)]
        return (np.abs(kp[:, 0] - kp[:, 1]) < self._tol).all((1, 2))

    def observe(self, rows: np.ndarray) -> np.ndarray:
        """(k, 36) observations of `rows` (with the observation noise)."""
        sel = self._sel(rows)
        pos, quat = self.flange_pos[sel], self.flange_quat[sel]
        if self.noisy_obs:
            pos, quat = pos.copy(), quat.copy()
        peg = np.cbrt(self.pins[sel] - self.holes[sel])
        if self.noisy_obs:
            for k, i in enumerate(rows):
                pos[k], quat[k] = self.noises[i].flange(pos[k], quat[k])
                peg[k] = self.noises[i].peg_features(peg[k])
        goal = self._goal[sel]
        obs = np.empty((len(rows), 2, 18))
        obs[..., 0:6] = encode_6d(quat_mul(goal[..., 3:], quat_conj(quat)))
        obs[..., 6:9] = goal[..., :3] - pos
        obs[..., 9:12] = peg
        obs[..., 12:18] = self.ewma[sel]
        return obs.reshape(-1, OBS_DIM)

    def reward(self, rows: np.ndarray) -> np.ndarray:
        """(k,) per arm: mean of exp(-s_p dx_i^2) and exp(-s_q v_j^2) minus the time penalty;
        summed over arms, plus the bonus on success (paper eq. R(s, t))."""
        r = self.cfg.task.reward
        sel = self._sel(rows)
        ref = self._ref[sel]
        terms = np.empty((len(rows), 2, 6))
        terms[..., :3] = self.flange_pos[sel] - ref[..., :3]
        terms[..., 3:] = quat_mul(ref[..., 3:], quat_conj(self.flange_quat[sel]))[..., 1:]
        shaped = np.exp(-self._scales * terms * terms).sum((1, 2)) / 6.0 - 2 * r.time_penalty
        return shaped + np.where(self.success[sel], r.success_bonus, 0.0)


class QuadInsert:
    """One simulation's task: `QuadInsert(sim, cfg, rng)` (a batch of one of its own) or
    `batch.view(i)`. Fields are scalars; calls act on this simulation only."""

    def __init__(self, sim: Simulation | None = None, cfg: EnvConfig | None = None,
                 rng: np.random.Generator | None = None, *, batch: QuadInsertBatch | None = None,
                 index: int = 0):
        self.batch = batch or QuadInsertBatch([sim], cfg, [rng or np.random.default_rng()])
        self.i = index
        self._rows = np.array([index])
        b = self.batch
        self.sim, self.cfg, self.osc = b.sims[index], b.cfg, b.osc
        self.worst_step_reward = b.worst_step_reward
        self._pin_local, self._hole_local = b._pin_local, b._hole_local

    # state of this row, as scalars / (2, k) views
    noise = property(lambda self: self.batch.noises[self.i])
    demo = property(lambda self: self.batch.demos[self.i],
                    lambda self, demo: self.batch.use_demo(self.i, demo))
    invalid_rotations = property(lambda self: int(self.batch.invalid_rotations[self.i]))

    def _field(name):  # noqa: N805  (a property factory used in the class body)
        def get(self):
            v = getattr(self.batch, name)[self.i]
            return v.item() if np.ndim(v) == 0 else v

        def put(self, value):
            getattr(self.batch, name)[self.i] = value
        return property(get, put)

    t = _field("t")
    success = _field("success")
    unstable = _field("unstable")
    ewma = _field("ewma")
    _pins = _field("pins")
    _holes = _field("holes")
    del _field

    def reset(self, demo: OriginalDemo) -> np.ndarray:
        return self.batch.reset(self.i, demo)

    def step(self, action: np.ndarray) -> None:
        """One control step of an 18-D action (validated by the caller)."""
        self.batch.step(np.reshape(action, (1, ACT_DIM)), self._rows)

    def command(self, action: np.ndarray) -> None:
        self.batch.command(np.reshape(action, (1, ACT_DIM)), self._rows)

    def after_physics(self) -> None:
        self.batch.after_physics(self._rows)

    def _refresh(self) -> None:
        self.batch.refresh(self._rows)

    def status(self, horizon: int) -> Status:
        """The episode's status after the last control step, for an episode of `horizon` steps."""
        return Status(*(bool(x) for x in self.batch.status(horizon, self._rows)[0]))

    def inserted(self) -> bool:
        return bool(self.batch.inserted(self._rows)[0])

    def observe(self) -> np.ndarray:
        return self.batch.observe(self._rows)[0]

    def reward(self) -> float:
        return float(self.batch.reward(self._rows)[0])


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
