"""Two UR5 arms on a rotating torso, each carrying a parallel gripper.

Kinematics follow the robot of the authors' reference implementation: the zero posture comes
from fixed body rotations, the arms reach toward +y. Links are solid capsules with the UR5
datasheet masses, so MuJoCo derives realistic inertias from the geometry. The torso hinge is
torque-driven: the operational-space controller moves it only through the arms' Jacobians.
"""
from __future__ import annotations

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
from dm_control import composer, mjcf

from bimanual.config import ArmConfig, GripperConfig, TorsoConfig
from bimanual.scene.collision import ROBOT, VISUAL
from bimanual.scene.gripper import Gripper

ARMS = ("left", "right")  # the order of every per-arm vector in this project


class BimanualRobot(composer.Entity):
    def _build(self, torso: TorsoConfig, arm: ArmConfig, gripper: GripperConfig):
        model = mjcf.RootElement(model="robot")
        self._mjcf_root = model
        column = model.worldbody.add("body", name="torso")
        self.torso_joint = column.add("joint", name="torso", type="hinge", axis=[0, 0, 1],
                                      armature=torso.armature)
        column.add("geom", name="column", type="cylinder",
                   size=[torso.column_radius, torso.column_height / 2],
                   pos=[0, 0, torso.column_height / 2], mass=torso.mass,
                   rgba=[0.5, 0.5, 0.55, 1], **VISUAL)
        self.torso_actuator = model.actuator.add("motor", name="torso", joint=self.torso_joint)
        self.arm_joints = {}
        self.arm_actuators = {}
        self.flanges = {}
        self.grippers = {}
        for side in ARMS:
            joints, flange = self._add_arm(column, side, arm)
            self.arm_joints[side] = joints
            self.arm_actuators[side] = [
                model.actuator.add("motor", name=f"{side}_{j.name}", joint=j) for j in joints
            ]
            self.flanges[side] = flange
            site = flange.add("site", name=f"{side}_tool", quat=[0.70710678, 0, -0.70710678, 0])
            g = Gripper(gripper, getattr(gripper.pad_contact, side), name=f"{side}_gripper")
            self.attach(g, site)
            self.grippers[side] = g

    def _add_arm(self, parent, side: str, cfg: ArmConfig):
        mirror = -1.0 if side == "left" else 1.0
        bx, by, bz = cfg.base_pos_right
        base = parent.add("body", name=f"{side}_base", pos=[mirror * bx, by, bz],
                          euler=[0, mirror * cfg.base_pitch, 0])
        base.add("geom", name=f"{side}_mount", type="cylinder", size=[0.045, 0.01],
                 rgba=[0.3, 0.3, 0.3, 1], mass=0.5, **VISUAL)
        body = base
        joints = []
        offsets = cfg.link_offsets + [[0.0, 0.0, 0.0]]
        for i in range(6):
            rot = list(cfg.link_rotations[i])
            if side == "left":
                rot = [-r for r in rot]
                if i == 0:
                    rot = [0.0, 0.0, 0.0]  # the left shoulder has no half turn (the reference's)
            body = body.add("body", name=f"{side}_link{i + 1}", pos=offsets[i], euler=rot)
            joints.append(body.add("joint", name=f"{side}_joint{i}", type="hinge",
                                   axis=cfg.joint_axes[i], range=[-cfg.joint_range, cfg.joint_range],
                                   limited=True, armature=cfg.armature, damping=cfg.joint_damping))
            end = offsets[i + 1] if i < 5 else [-0.02, 0.0, 0.0]
            body.add("geom", name=f"{side}_link{i + 1}_geom", type="capsule",
                     fromto=[0, 0, 0] + list(end), size=[cfg.link_radii[i]],
                     mass=cfg.link_masses[i], rgba=[0.7, 0.72, 0.75, 1], **ROBOT)
        return joints, body

    @property
    def mjcf_model(self):
        return self._mjcf_root
