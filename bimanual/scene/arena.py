"""The world: floor, lights, cameras and the physics options."""
from __future__ import annotations

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
from dm_control import composer

from bimanual.config import PhysicsConfig
from bimanual.scene.collision import ENVIRONMENT


class Arena(composer.Arena):
    def _build(self, physics: PhysicsConfig, name: str = "arena"):
        super()._build(name=name)
        model = self.mjcf_model
        opt = model.option
        opt.timestep = physics.timestep
        opt.solver = physics.solver
        opt.cone = physics.cone
        opt.impratio = physics.impratio
        opt.iterations = physics.iterations
        opt.ls_iterations = physics.ls_iterations
        opt.tolerance = physics.tolerance
        opt.noslip_iterations = physics.noslip_iterations
        opt.gravity = physics.gravity
        model.visual.quality.shadowsize = 0  # offscreen rendering without shadows is much faster
        model.worldbody.add("geom", name="floor", type="plane", size=[3, 3, 0.1],
                            rgba=[0.85, 0.85, 0.8, 1], **ENVIRONMENT)
        model.worldbody.add("light", name="top", pos=[0.2, 0.4, 2.5], dir=[0, 0, -1],
                            directional=True)
        model.asset.add("texture", name="sky", type="skybox", builtin="gradient",
                        rgb1=[0.55, 0.65, 0.8], rgb2=[0.1, 0.1, 0.15], width=64, height=64)
        model.worldbody.add("camera", name="front", pos=[0.2, 2.1, 1.25],
                            xyaxes=[-1, 0, 0, 0, -0.555, 0.832])
        model.worldbody.add("camera", name="pegs", pos=[0.1, 1.15, 0.35],
                            xyaxes=[-1, 0, 0, 0, -0.6, 0.8])
