"""MJCF entities of the scene (no RL logic here) and the function that assembles them."""
from __future__ import annotations

import math

from bimanual.config import SceneConfig
from bimanual.scene.adapters import HoleAdapter, PegAdapter
from bimanual.scene.arena import Arena
from bimanual.scene.robot import ARMS, BimanualRobot


class Scene:
    """The assembled world: arena with the robot, the peg adapter (welded or free, as the
    variant says) and the free hole adapter."""

    def __init__(self, cfg: SceneConfig):
        self.cfg = cfg
        self.arena = Arena(cfg.physics)
        self.robot = BimanualRobot(cfg.torso, cfg.arm, cfg.gripper)
        self.pegs = PegAdapter(cfg.peg_adapter)
        self.holes = HoleAdapter(cfg.hole_adapter)
        self.arena.attach(self.robot)
        peg = cfg.peg_adapter
        yaw = math.radians(peg.yaw_deg)
        frame = self.arena.attach(self.pegs)
        frame.pos = peg.pos
        frame.quat = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
        self.peg_joint = frame.add("freejoint", name="peg_adapter") if peg.free else None
        self.hole_frame = self.arena.attach(self.holes)
        self.hole_joint = self.hole_frame.add("freejoint", name="hole_adapter")


__all__ = ["Scene", "ARMS", "Arena", "BimanualRobot", "HoleAdapter", "PegAdapter"]
