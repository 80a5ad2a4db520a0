"""A Robotiq 2F-85-like parallel gripper with a wrist force/torque sensor.

Two pads on coupled slides (85 mm stroke) squeezed by one constant-force motor: the adapter
is held by friction only. The frame's origin is the flange; +z is the approach axis.
"""
from __future__ import annotations

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
from dm_control import composer, mjcf

from bimanual.config import ContactConfig, GripperConfig
from bimanual.scene.collision import ROBOT, VISUAL, contact_attributes


class Gripper(composer.Entity):
    def _build(self, cfg: GripperConfig, pad_contact: ContactConfig, name: str = "gripper"):
        self._cfg = cfg
        model = mjcf.RootElement(model=name)
        self._mjcf_root = model
        body = model.worldbody.add("body", name="base")
        self.ft_site = body.add("site", name="ft", size=[0.01], rgba=[1, 0, 0, 0.3])
        body.add(
            "geom", name="housing", type="cylinder", size=[cfg.body_radius, cfg.body_length / 2],
            pos=[0, 0, cfg.body_length / 2], mass=cfg.body_mass, rgba=[0.15, 0.15, 0.15, 1],
            **VISUAL,
        )
        pad = cfg.pad_half_size
        half_open = cfg.stroke / 2
        self.fingers = []
        self.pads = []
        for side, sign in (("pos", 1.0), ("neg", -1.0)):
            finger = body.add("body", name=f"finger_{side}",
                              pos=[0, sign * (half_open + pad[1]), cfg.flange_to_pad_centre])
            joint = finger.add("joint", name=f"slide_{side}", type="slide", axis=[0, -sign, 0],
                               range=[0, half_open], limited=True, damping=cfg.finger_damping)
            # finger link from the housing down to the pad (visual only)
            link_len = cfg.flange_to_pad_centre - cfg.body_length
            finger.add("geom", name=f"link_{side}", type="box",
                       size=[pad[0], pad[1], link_len / 2 + pad[2] / 2],
                       pos=[0, sign * pad[1], -link_len / 2], mass=cfg.finger_mass,
                       rgba=[0.3, 0.3, 0.3, 1], **VISUAL)
            self.pads.append(finger.add(
                "geom", name=f"pad_{side}", type="box", size=pad, mass=1e-3,
                rgba=[0.1, 0.5, 0.8, 1], **contact_attributes(pad_contact), **ROBOT,
            ))
            self.fingers.append(joint)
        model.equality.add("joint", name="couple", joint1=self.fingers[1], joint2=self.fingers[0],
                           polycoef=[0, 1, 0, 0, 0], solref=[0.006, 1])
        self.actuator = model.actuator.add(
            "motor", name="squeeze", joint=self.fingers[0], gear=[1],
            ctrlrange=[-cfg.max_force, cfg.max_force], ctrllimited=True,
        )
        self.force_sensor = model.sensor.add("force", name="force", site=self.ft_site)
        self.torque_sensor = model.sensor.add("torque", name="torque", site=self.ft_site)

    @property
    def mjcf_model(self):
        return self._mjcf_root
