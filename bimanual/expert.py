"""Scripted experts.

`WaypointExpert` (ref §3.1) drives the OSC straight to pose targets defined in an object's
frame: it picks the holed adapter up (open, approach, squeeze, lift) and carries it to the
hover pose above the pins, recording the flange course of the transfer. That produces the
original demonstrations. All timeouts are in simulated time, so the result is a pure function
of the seed.
"""
from __future__ import annotations

import math

import numpy as np

from bimanual.config import EnvConfig
from bimanual.controller import OperationalSpaceController
from bimanual.demos import OriginalDemo
from bimanual.rotations import quat_mul, quat_rotate, yaw_quat
from bimanual.scene import ARMS
from bimanual.sim import Simulation

# the flange frame that points the gripper down: Rz(yaw) * Ry(-90 deg) (ref §3.1)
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
        err = self.osc.pose_error(tp, tq)
        total = sum(np.linalg.norm(err[i:i + 3]) for i in range(0, 12, 3))
        vel = self.sim.data.cvel[self.sim.flange_bodies]
        speed = np.abs(vel).max()
        return total < p.waypoint_tolerance and speed < p.waypoint_velocity_tolerance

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
        import mujoco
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
        yaw0 = yaw_of(quat0)
        self._run(lambda: (lift[0], np.stack([grip_orientation(yaw_of(sim.object_pose()[1]))] * 2)),
                  self.close_force, p.waypoint_max_time)
        lifted = sim.object_pose()[0][2] - pos0[2]
        if lifted < 0.5 * (lift_height - p.grasp_height):
            raise PickupFailed(f"the adapter rose only {lifted * 1000:.1f} mm during the lift")
        del yaw0

    def transfer(self) -> np.ndarray:
        """Carry the held adapter to the hover pose above the pins; returns the course."""
        p = self.cfg.task.pickup
        sim = self.sim
        peg_pos, peg_quat = sim.peg_pose()
        goal_p, _ = self._frame_targets(peg_pos, peg_quat, p.hover_height)
        course: list[np.ndarray] = []
        targets = lambda: (goal_p, np.stack([grip_orientation(yaw_of(sim.object_pose()[1]))] * 2))  # noqa: E731
        self._run(targets, self.close_force, p.transfer_max_time, record=course)
        course_arr = np.asarray(course)
        final = np.stack([course_arr[-1, 0:3], course_arr[-1, 7:10]])
        if np.linalg.norm(final - goal_p, axis=1).max() > 0.02:
            raise PickupFailed("the transfer did not reach the hover pose")
        return course_arr

    def original_demo(self, seed: int) -> OriginalDemo:
        """One original demo from its own seed: draw the start, pick up, save state, transfer."""
        s = self.cfg.task.start
        rng = np.random.default_rng(seed)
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
