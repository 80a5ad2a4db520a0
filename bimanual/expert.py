"""Scripted experts.

`WaypointExpert` drives the OSC straight to pose targets defined in an object's
frame: it picks the holed adapter up (open, approach, squeeze, lift) and carries it to the
hover pose above the pins, recording the flange course of the transfer. That produces the
original demonstrations. All timeouts are in simulated time, so the result is a pure function
of the seed.

`PathInsertionExpert` (paper Alg. 1) acts in the task: PID path following on the
demo's time-indexed course, then PID insertion on the pin-hole offsets. Its phase is its own
state, advanced from the state each control step reaches: it switches to insertion, for good,
once the task has succeeded or, after `success.min_time`, when both flanges are at the hover pose
(the demo's goal: |p - p_goal| < hover_pos_tol and |vec(q q_goal^-1)| < hover_rot_tol).
`expert_episode` runs it from a demo's post-grasp state; its records are what datasets store.
"""
from __future__ import annotations

import math

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
import mujoco

import numpy as np

from bimanual import linalg, seeding
from bimanual.config import EnvConfig
from bimanual.controller import OperationalSpaceController
from bimanual.course import OriginalDemo
from bimanual.rotations import encode_6d, quat_mul, quat_rotate, yaw_quat
from bimanual.scene import ARMS
from bimanual.sim import Simulation
from bimanual.task import ACT_DIM, OBS_DIM, QuadInsert

# the flange frame that points the gripper down: Rz(yaw) * Ry(-90 deg), as in the authors'
# reference implementation
_DOWN = np.array([math.cos(-math.pi / 4), 0.0, math.sin(-math.pi / 4), 0.0])


def yaw_of(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def grip_orientation(yaw: float) -> np.ndarray:
    return quat_mul(yaw_quat(yaw), _DOWN)


class PickupFailed(RuntimeError):
    """The adapter was not held after the pick-up or slipped during the transfer."""


class WaypointExpert:
    def __init__(self, sim: Simulation, cfg: EnvConfig):
        self.sim = sim
        self.cfg = cfg
        self.osc = OperationalSpaceController(sim, cfg.controller)
        p = cfg.task.pickup
        self.grasp_y = np.array([p.grasp_y_left, p.grasp_y_right])
        g = cfg.scene.gripper
        self.close_force = g.close_force * (cfg.noise.strong_grip_factor
                                            if cfg.noise.strong_grip else 1.0)
        self.open_force = g.open_force
        self.on_step = None  # optional callback after every control step (video frames)

    # ------------------------------------------------------------------ target construction
    def _frame_targets(self, pos, quat, height, yaw=None):
        """Flange targets above each handle's grasp line, in the frame (pos, quat)."""
        offsets = np.stack([[0.0, y, height] for y in self.grasp_y])
        tp = pos + quat_rotate(quat, offsets)
        yaw = yaw_of(quat) if yaw is None else yaw
        tq = np.stack([grip_orientation(yaw)] * 2)
        return tp, tq

    def _converged(self, tp, tq) -> bool:
        p = self.cfg.task.pickup
        err = self.osc.pose_error(tp, tq).reshape(2, 2, 3)  # arm, (pos, rot), xyz
        norms = linalg.norm(err)
        speed = np.abs(self.sim.data.cvel[self.sim.flange_bodies]).max()
        return (norms[:, 0].sum() < p.waypoint_tolerance
                and norms[:, 1].max() < p.waypoint_rot_tolerance
                and speed < p.waypoint_velocity_tolerance)

    def _run(self, targets, grip, max_time, record=None, fixed_steps=None):
        sim = self.sim
        p = self.cfg.task.pickup
        steps = fixed_steps or int(round(max_time / sim.control_dt))
        for k in range(steps):
            tp, tq = targets()
            self.osc.compute(tp, tq)
            sim.set_gripper_force(grip)
            sim.step()
            if sim.is_unstable():
                raise PickupFailed("the simulation diverged during a waypoint")
            if self.on_step is not None:
                self.on_step()
            if record is not None:
                fp, fq = sim.flange_pos(), sim.flange_quat()
                record.append(np.concatenate([fp[0], fq[0], fp[1], fq[1]]))
            if fixed_steps is None and k >= p.waypoint_min_steps and self._converged(tp, tq):
                return k + 1
        return steps

    # ------------------------------------------------------------------------ pick-up
    def place_adapter(self, pos, quat) -> None:
        sim = self.sim
        sim.set_state(sim.initial_state)
        a = sim.object_qpos
        sim.data.qpos[a:a + 3] = pos
        sim.data.qpos[a + 3:a + 7] = quat
        sim.data.qvel[:] = 0.0
        mujoco.mj_forward(sim.model, sim.data)

    def pick_up(self, start_pos, start_quat, lift_height: float) -> None:
        """Open, approach, squeeze and lift; the adapter must end up held by both grippers."""
        p = self.cfg.task.pickup
        sim = self.sim
        self.place_adapter(start_pos, start_quat)
        obj = lambda h: (lambda: self._frame_targets(*sim.object_pose(), h))  # noqa: E731
        self._run(obj(p.approach_height), self.open_force, p.waypoint_max_time)
        self._run(obj(p.approach_height), self.open_force, 0,
                  fixed_steps=max(1, int(round(p.open_time / sim.control_dt))))
        self._run(obj(p.grasp_height), self.open_force, p.waypoint_max_time)
        hold = self._frame_targets(*sim.object_pose(), p.grasp_height)
        self._run(lambda: hold, self.close_force, 0,
                  fixed_steps=max(1, int(round(p.squeeze_time / sim.control_dt))))
        pos0, quat0 = sim.object_pose()
        lift = self._frame_targets(pos0, quat0, lift_height)
        self._run(lambda: (lift[0], np.stack([grip_orientation(yaw_of(sim.object_pose()[1]))] * 2)),
                  self.close_force, p.waypoint_max_time)
        lifted = sim.object_pose()[0][2] - pos0[2]
        if lifted < 0.5 * (lift_height - p.grasp_height):
            raise PickupFailed(f"the adapter rose only {lifted * 1000:.1f} mm during the lift")

    def transfer(self) -> np.ndarray:
        """Carry the held adapter to the hover pose above the pins; returns the course.

        The position targets slide from the start to the hover pose at `transfer_speed`; the
        orientation follows the adapter's yaw, which the two targets turn toward the pegs'."""
        p = self.cfg.task.pickup
        sim = self.sim
        peg_pos, peg_quat = sim.peg_pose()
        goal_p, _ = self._frame_targets(peg_pos, peg_quat, p.hover_height)
        start = sim.flange_pos()
        duration = max(linalg.norm(goal_p - start).max() / p.transfer_speed,
                       sim.control_dt)
        k = [0]

        def targets():
            k[0] += 1
            f = min(1.0, k[0] * sim.control_dt / duration)
            yaw = yaw_of(sim.object_pose()[1])
            return start + f * (goal_p - start), np.stack([grip_orientation(yaw)] * 2)

        course: list[np.ndarray] = []
        self._run(targets, self.close_force, 0, record=course,
                  fixed_steps=int(np.ceil(duration / sim.control_dt)))
        self._run(targets, self.close_force, p.transfer_max_time, record=course)
        course_arr = np.asarray(course)
        final = np.stack([course_arr[-1, 0:3], course_arr[-1, 7:10]])
        if linalg.norm(final - goal_p).max() > 0.02:
            raise PickupFailed("the transfer did not reach the hover pose")
        return course_arr

    def original_demo(self, seed: int) -> OriginalDemo:
        """One original demo from its own seed: draw the start, pick up, save state, transfer."""
        s = self.cfg.task.start
        rng = seeding.generator(seed, seeding.Purpose.ORIGINAL_DEMO)
        x = rng.uniform(*s.x_range)
        y = rng.uniform(*s.y_range)
        yaw = math.radians(rng.uniform(*s.yaw_deg_range))
        lift = s.lift_base + rng.uniform(0.0, s.lift_extra)
        start_pos = np.array([x, y, 0.0])
        start_quat = yaw_quat(yaw)
        self.pick_up(start_pos, start_quat, lift)
        state = self.sim.get_state()
        course = self.transfer()
        self.check_held()
        return OriginalDemo(seed, course, start_pos, start_quat, lift, state)

    def complete(self, demo: OriginalDemo) -> OriginalDemo:
        """Give an imported demo (course, start pose, lift) its post-grasp state by picking
        the adapter up from that start pose; the imported course is kept as it is."""
        self.pick_up(np.asarray(demo.start_pos, float), np.asarray(demo.start_quat, float),
                     float(demo.lift_height))
        return OriginalDemo(demo.seed, demo.course, demo.start_pos, demo.start_quat,
                            demo.lift_height, self.sim.get_state())

    def check_held(self) -> None:
        """Both handles are still between their pads."""
        d = self.sim.data
        for side in ARMS:
            pads = self.sim.pad_geoms[side]
            handle = self.sim.handle_geoms[side]
            touching = sum(1 for c in d.contact[:d.ncon]
                           if handle in (c.geom1, c.geom2) and (c.geom1 in pads or c.geom2 in pads))
            if touching == 0:
                raise PickupFailed(f"the {side} gripper lost the adapter")


class _PID:
    """PID on a (2, 3) error; the integral is a per-step sum clamped per component and the
    derivative the difference from the previous error, as in the reference."""

    def __init__(self, p, i, d, clamp):
        self.p, self.i, self.d, self.clamp = p, i, d, clamp
        self.reset()

    def reset(self):
        self.integral = np.zeros((2, 3))
        self.prev = None

    def __call__(self, e: np.ndarray) -> np.ndarray:
        self.integral = np.clip(self.integral + e, -self.clamp, self.clamp)
        de = np.zeros_like(e) if self.prev is None else e - self.prev
        self.prev = e.copy()
        return self.p * e + self.i * self.integral + self.d * de


class PathInsertionExpert:
    """Paper Alg. 1: PID path following on the time-indexed course, then, once `inserting`
    (both flanges at the hover pose after min_time, or the task already succeeded), PID on the
    pin-hole offsets with the object-to-object rotation. Reads true state; returns the 18-D
    action *with* the env's action noise (what datasets record and DAgger labels).

    Contract: `reset()` with every task reset, then `act()` once per control step, after the
    step and before the next (its phase advances there, from the state the step reached)."""

    def __init__(self, task: QuadInsert):
        self.task = task
        e = task.cfg.expert
        self.path_pid = _PID(e.path.p, e.path.i, e.path.d, e.path.integral_clamp)
        self.insert_pid = _PID(e.insert.p, e.insert.i, e.insert.d, e.insert.integral_clamp)
        self.pre_gain = np.asarray(e.insert_pre_gain, dtype=float)
        self.rot_integral = np.zeros(3)
        self.inserting = False  # the phase: path following until True, insertion after
        self._q = np.zeros(4)
        self._n = np.zeros(4)
        self._hq = np.zeros(4)
        self._hn = np.zeros(4)

    def reset(self) -> None:
        self.path_pid.reset()
        self.insert_pid.reset()
        self.rot_integral[:] = 0.0
        self.inserting = False

    def update_phase(self) -> None:
        """Switch to insertion (for good) from the state the last control step reached."""
        task = self.task
        if task.t == 0:  # an episode's start state: no step taken yet, path following
            self.inserting = False
            return
        if self.inserting:
            return
        if task.success:
            self.inserting = True
            return
        s = task.cfg.task.success
        if task.t * task.sim.control_dt <= s.min_time:
            return
        self.inserting = self._at_hover(s.hover_pos_tol, s.hover_rot_tol)

    def _at_hover(self, pos_tol: float, rot_tol: float) -> bool:
        """Both flanges at the demo's goal pose: position within pos_tol, and the vector part of
        q q_goal^-1 shorter than rot_tol."""
        task = self.task
        d = task.sim.data
        gp, gq = task.demo.goal_pos, task.demo.goal_quat
        for i, b in enumerate(task.sim.flange_bodies):
            if linalg.norm(d.xpos[b] - gp[i]) >= pos_tol:
                return False
            mujoco.mju_negQuat(self._hn, gq[i])
            mujoco.mju_mulQuat(self._hq, d.xquat[b], self._hn)
            if linalg.norm(self._hq[1:]) >= rot_tol:
                return False
        return True

    def clean_action(self):
        """(delta quats (2, 4), velocities (2, 3)) before action noise."""
        task = self.task
        d = task.sim.data
        fb = task.sim.flange_bodies
        dq = np.empty((2, 4))
        if not self.inserting:
            course = task.demo.course
            k = min(task.t + 1, len(course) - 2)
            ref_p, ref_q = task.demo.reference(k)
            vel = self.path_pid(ref_p - d.xpos[fb])
            for i in range(2):
                mujoco.mju_negQuat(self._n, d.xquat[fb[i]])
                mujoco.mju_mulQuat(dq[i], ref_q[i], self._n)
            return dq, vel
        pins, holes = task._pins, task._holes
        vel = self.insert_pid((pins - holes) * self.pre_gain)
        peg_q = d.xquat[task.sim.peg_body]
        mujoco.mju_negQuat(self._n, d.xquat[task.sim.object_body])
        mujoco.mju_mulQuat(self._q, peg_q, self._n)
        e = task.cfg.expert
        if e.insert_rot_i > 0:  # optional integral on the rotation error (off in the reference)
            rv = np.zeros(3)
            mujoco.mju_quat2Vel(rv, self._q, 1.0)
            bound = e.insert_rot_clamp / e.insert_rot_i
            self.rot_integral = np.clip(self.rot_integral + rv, -bound, bound)
            angle = e.insert_rot_i * linalg.norm(self.rot_integral)
            if angle > 0:
                extra = np.zeros(4)
                axis = self.rot_integral / linalg.norm(self.rot_integral)
                mujoco.mju_axisAngle2Quat(extra, axis, angle)
                mujoco.mju_mulQuat(self._q, extra, self._q.copy())
        dq[0] = dq[1] = self._q
        return dq, vel

    def act(self) -> np.ndarray:
        """The 18-D action for the task's current state (advances the phase first)."""
        self.update_phase()
        dq, vel = self.clean_action()
        dq, vel = self.task.noise.action(dq, vel)
        a = np.empty((2, 9))
        a[:, :6] = encode_6d(dq)
        a[:, 6:] = vel
        return a.reshape(ACT_DIM)


def expert_episode(task: QuadInsert, expert: PathInsertionExpert, demo: OriginalDemo,
                   horizon: int) -> dict:
    """Run the two-stage expert from a demo's start state; (o_t, a_t, r_t, o_t+1) aligned.

    The episode ends as the task's status says: terminated (success; a diverged step is not
    recorded) or truncated at `horizon`. Returns the episode's arrays plus `success`, `return`,
    `length` and `unstable`."""
    obs = task.reset(demo)
    expert.reset()
    rec = {k: [] for k in ("observation", "action", "reward", "next_observation",
                           "terminated", "truncated")}
    for _ in range(horizon):
        a = expert.act()
        task.step(a)
        status = task.status(horizon)
        if status.unstable:
            break
        nxt = task.observe()
        rec["observation"].append(obs)
        rec["action"].append(a)
        rec["reward"].append(task.reward())
        rec["next_observation"].append(nxt)
        rec["terminated"].append(status.terminated)
        rec["truncated"].append(status.truncated)
        obs = nxt
        if status.terminated:
            break
    out = {k: np.asarray(v) for k, v in rec.items()}
    out["observation"] = out["observation"].reshape(-1, OBS_DIM)
    out["next_observation"] = out["next_observation"].reshape(-1, OBS_DIM)
    out["action"] = out["action"].reshape(-1, ACT_DIM)
    out.update(success=bool(task.success), unstable=bool(task.unstable),
               length=len(rec["action"]), **{"return": float(np.sum(out["reward"]))})
    return out
