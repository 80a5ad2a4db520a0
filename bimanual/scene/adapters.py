"""The two adapters of the insertion task, built from primitives and procedural convex meshes.

PegAdapter: a plate, four stands and four chamfered pins (Ø10 mm); welded to the world or free
on the floor, as the scene's variant says.
HoleAdapter: a light bar with two handles and four flaps, each flap tiled by convex pieces
around an Ø11 mm hole (a ring of boxes, or the reference's 32-gon profile as prisms), so MuJoCo
collides with a real hole (1 mm diametral clearance): it collides a mesh as its convex hull.
"""
from __future__ import annotations

import math

from bimanual import native  # noqa: F401  (first: torch before MuJoCo's renderer)
import numpy as np
from dm_control import composer, mjcf

from bimanual.config import HoleAdapterConfig, PegAdapterConfig
from bimanual.scene.collision import ENVIRONMENT, OBJECT, contact_attributes


def pin_vertices(cfg: PegAdapterConfig) -> np.ndarray:
    """Vertices of one convex pin: straight shank, chamfer to a smaller radius, cone tip."""
    n = cfg.pin_segments
    z0 = cfg.stand_height  # the pin starts on the stand top (relative to the plate top)
    rings = [
        (cfg.pin_radius, z0),
        (cfg.pin_radius, z0 + cfg.pin_shank),
        (cfg.chamfer_radius, z0 + cfg.pin_shank + cfg.chamfer_height),
    ]
    verts = []
    for r, z in rings:
        for k in range(n):
            a = 2 * math.pi * k / n
            verts.append([r * math.cos(a), r * math.sin(a), z])
    verts.append([0.0, 0.0, z0 + cfg.pin_shank + cfg.chamfer_height + cfg.tip_height])
    return np.asarray(verts)


class PegAdapter(composer.Entity):
    def _build(self, cfg: PegAdapterConfig):
        model = mjcf.RootElement(model="peg_adapter")
        self._mjcf_root = model
        sx, sy, sz = cfg.plate_size
        top = sz
        body = model.worldbody.add("body", name="body")
        if cfg.free:  # a welded body's inertia plays no part (and would change the model)
            body.add("inertial", pos=[0, 0, 0], mass=cfg.mass, diaginertia=cfg.inertia)
        common = dict(rgba=[0.55, 0.55, 0.6, 1], **contact_attributes(cfg.contact), **ENVIRONMENT)
        body.add("geom", name="plate", type="box", size=[sx / 2, sy / 2, sz / 2],
                 pos=[0, 0, sz / 2], **common)
        mesh = model.asset.add("mesh", name="pin", vertex=pin_vertices(cfg).ravel().tolist())
        self.pins = []
        for i, (x, y) in enumerate(cfg.pin_xy):
            body.add("geom", name=f"stand{i}", type="cylinder",
                     size=[cfg.stand_radius, cfg.stand_height / 2],
                     pos=[x, y, top + cfg.stand_height / 2], **common)
            self.pins.append(body.add("geom", name=f"pin{i}", type="mesh", mesh=mesh,
                                      pos=[x, y, top], **dict(common, rgba=[0.8, 0.6, 0.2, 1])))
        self.body = body

    @property
    def mjcf_model(self):
        return self._mjcf_root


def hole_ring_boxes(cfg: HoleAdapterConfig):
    """(pos, half-size, yaw) of the boxes that tile one flap around its hole, flap frame.

    A ring of `ring_pieces` boxes whose inner faces sit at the hole radius, then four strips
    that fill the square flap outside a square inscribed in the ring.
    """
    fx, fy, fz = (s / 2 for s in cfg.flap_size)
    n = cfg.ring_pieces
    r_in, r_out = cfg.hole_radius, cfg.ring_outer_radius
    half_tangential = r_out * math.tan(math.pi / n)
    pieces = []
    for k in range(n):
        a = 2 * math.pi * k / n
        rc = (r_in + r_out) / 2
        pieces.append(([rc * math.cos(a), rc * math.sin(a), fz],
                       [(r_out - r_in) / 2, half_tangential, fz], a))
    inner = r_out / math.sqrt(2.0)  # square covered by the ring
    strip = (fy - inner) / 2
    pieces.append(([0, inner + strip, fz], [fx, strip, fz], 0.0))
    pieces.append(([0, -inner - strip, fz], [fx, strip, fz], 0.0))
    side = (fx - inner) / 2
    pieces.append(([inner + side, 0, fz], [side, inner, fz], 0.0))
    pieces.append(([-inner - side, 0, fz], [side, inner, fz], 0.0))
    return pieces


def hole_prisms(cfg: HoleAdapterConfig) -> list[np.ndarray]:
    """Vertices (8, 3) of the convex prisms that tile one flap around its hole, flap frame.

    The hole is a `ring_pieces`-gon whose vertices lie at the hole radius (the reference's
    32-gon profile); piece k is the part of the square flap between the rays through polygon
    vertices k and k + 1, outside edge k: convex (a wedge of the square, cut by a chord), its
    outer side along the flap's edge (a flap corner between the rays adds a vertex)."""
    fx, fy, fz = (s / 2 for s in cfg.flap_size)
    n, r = cfg.ring_pieces, cfg.hole_radius

    def on_edge(a: float) -> list[float]:  # where the ray at angle a leaves the flap
        c, s_ = math.cos(a), math.sin(a)
        t = min(fx / abs(c) if abs(c) > 1e-12 else math.inf, fy / abs(s_) if abs(s_) > 1e-12 else math.inf)
        return [t * c, t * s_]

    corners = [(math.atan2(sy * fy, sx * fx) % (2 * math.pi), [sx * fx, sy * fy])
               for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    pieces = []
    for k in range(n):
        a0, a1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
        outline = [[r * math.cos(a0), r * math.sin(a0)], on_edge(a0)]
        outline += [xy for a, xy in sorted(corners) if a0 + 1e-12 < a < a1 - 1e-12]
        outline += [on_edge(a1), [r * math.cos(a1), r * math.sin(a1)]]
        pieces.append(np.asarray([[x, y, z] for z in (0.0, 2 * fz) for x, y in outline]))
    return pieces


class HoleAdapter(composer.Entity):
    def _build(self, cfg: HoleAdapterConfig):
        model = mjcf.RootElement(model="hole_adapter")
        self._mjcf_root = model
        body = model.worldbody.add("body", name="body")
        bx, by, bz = cfg.bar_size
        # an explicit inertial: given, or that of the light, long plastic bar about its centre
        inertia = cfg.inertia if cfg.inertia is not None else [
            cfg.mass * (by ** 2 + bz ** 2) / 12, cfg.mass * (bx ** 2 + bz ** 2) / 12,
            cfg.mass * (bx ** 2 + by ** 2) / 12]
        com = cfg.com if cfg.com is not None else [0, 0, bz / 2]
        body.add("inertial", pos=com, mass=cfg.mass, diaginertia=inertia)
        common = dict(rgba=[0.2, 0.6, 0.3, 1], **contact_attributes(cfg.contact), **OBJECT)
        ring = dict(common, **contact_attributes(cfg.hole_contact))
        body.add("geom", name="bar", type="box", size=[bx / 2, by / 2, bz / 2], pos=[0, 0, bz / 2],
                 **common)
        hx, hy, hz = cfg.handle_size
        self.handles = {}
        for side, y in (("left", cfg.handle_y_left), ("right", cfg.handle_y_right)):
            self.handles[side] = body.add(
                "geom", name=f"handle_{side}", type="box", size=[hx / 2, hy / 2, hz / 2],
                pos=[0, y, cfg.handle_z + hz / 2], **common)
        self.hole_geoms = []
        if cfg.hole_shape == "prisms":  # one mesh per piece, shared by the four flaps
            meshes = [model.asset.add("mesh", name=f"hole_piece{j}", vertex=v.ravel().tolist())
                      for j, v in enumerate(hole_prisms(cfg))]
        for i, (x, y) in enumerate(cfg.hole_xy):
            if cfg.hole_shape == "prisms":
                for j, mesh in enumerate(meshes):
                    self.hole_geoms.append(body.add("geom", name=f"flap{i}_{j}", type="mesh",
                                                    mesh=mesh, pos=[x, y, 0.0], **ring))
                continue
            for j, (p, s, yaw) in enumerate(hole_ring_boxes(cfg)):
                self.hole_geoms.append(body.add(
                    "geom", name=f"flap{i}_{j}", type="box", size=s,
                    pos=[x + p[0], y + p[1], p[2]], euler=[0, 0, yaw], **ring))
        self.body = body

    @property
    def mjcf_model(self):
        return self._mjcf_root
