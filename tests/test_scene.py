"""The compiled model has the geometry of the authors' reference implementation: kinematics,
pins, holes, clearance."""
import math

import mujoco
import numpy as np
import pytest

from bimanual.scene import ARMS
from bimanual.scene.adapters import hole_prisms, hole_ring_boxes, pin_vertices
from bimanual.sim import Simulation


@pytest.fixture(scope="module")
def sim(cfg):
    return Simulation(cfg.scene)


def test_zero_posture_flanges_match_reference(sim):
    pos = sim.flange_pos()
    assert np.allclose(pos[0], [-0.3015, 0.4652, 0.4024], atol=5e-4)  # left
    assert np.allclose(pos[1], [0.3015, 0.4652, 0.4024], atol=5e-4)  # right
    for i in range(2):  # the gripper's approach axis points down at the zero posture
        tool = sim.data.site_xmat[sim.ft_sites[i]].reshape(3, 3)
        assert tool[2, 2] < -0.99


def test_thirteen_controlled_joints_and_actuators(sim):
    assert len(sim.dofs) == 13 and len(set(sim.dofs.tolist())) == 13
    assert len(sim.actuators) == 13
    assert sim.model.nsensor == 4  # force + torque at each flange


def test_pin_and_hole_diameters_give_1mm_clearance(sim, cfg):
    m = sim.model
    pin_geoms = [i for i in range(m.ngeom) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i)
                 and mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i).endswith("pin0")]
    assert len(pin_geoms) == 1
    mesh = m.geom_dataid[pin_geoms[0]]
    v = m.mesh_vert[m.mesh_vertadr[mesh]:m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
    # compiled mesh is centred: measure the shank radius from the widest ring
    r = np.linalg.norm(v[:, :2] - v[:, :2].mean(axis=0), axis=1).max()
    assert r == pytest.approx(0.005, abs=2e-5)
    # the hole: every ring box's inner face sits at the hole radius
    ring = hole_ring_boxes(cfg.scene.hole_adapter)[: cfg.scene.hole_adapter.ring_pieces]
    inner = [math.hypot(p[0], p[1]) - s[0] for p, s, _ in ring]
    assert np.allclose(inner, 0.0055, atol=1e-9)
    assert len(ring) >= 16
    assert 2 * (min(inner) - r) == pytest.approx(0.001, abs=5e-5)


def _polygon_area(xy: np.ndarray) -> float:
    """Area of a convex polygon's vertices in any order (sorted by angle about the centroid)."""
    c = xy.mean(axis=0)
    xy = xy[np.argsort(np.arctan2(xy[:, 1] - c[1], xy[:, 0] - c[0]))]
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


@pytest.mark.parametrize("pieces", [32, 12])
def test_prism_holes_tile_the_flap_around_the_references_polygon(cfg, pieces):
    """`hole_shape=prisms`: one convex prism per edge of a `pieces`-gon whose vertices lie at
    the hole radius; together they cover the flap minus the polygon exactly (a flap corner
    between two rays, as with 12 pieces, becomes a fifth outline vertex), 5 mm thick."""
    import dataclasses

    h = dataclasses.replace(cfg.scene.hole_adapter, hole_shape="prisms", ring_pieces=pieces)
    prisms = hole_prisms(h)
    assert len(prisms) == pieces
    r = h.hole_radius
    polygon = 0.5 * pieces * r * r * math.sin(2 * math.pi / pieces)
    areas = [_polygon_area(p[p[:, 2] == 0][:, :2]) for p in prisms]
    assert sum(areas) == pytest.approx(h.flap_size[0] * h.flap_size[1] - polygon, rel=1e-12)
    for p in prisms:
        inner = np.sort(np.linalg.norm(p[:, :2], axis=1))[:4]  # the edge's two vertices, twice
        assert np.allclose(inner, r, atol=1e-12)
        assert set(np.round(p[:, 2], 9)) == {0.0, h.flap_size[2]}
    # the narrowest gap: the polygon's inscribed radius against the pin's 5 mm
    assert 2 * (r * math.cos(math.pi / 32) - 0.005) == pytest.approx(0.00095, abs=1e-5)


def test_a_scene_with_prism_holes_compiles_with_its_holes_over_the_pins():
    from bimanual.config import load_env_config

    cfg = load_env_config("zero_noise", ["scene.hole_adapter.hole_shape=prisms",
                                         "scene.hole_adapter.ring_pieces=32"])
    sim = Simulation(cfg.scene)
    m = sim.model
    for i, (x, y) in enumerate(cfg.scene.hole_adapter.hole_xy):
        ids = [g for g in range(m.ngeom) if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
                                             or "").startswith(f"hole_adapter/flap{i}_")]
        assert len(ids) == 32 and all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in ids)
        assert np.allclose(m.geom_pos[ids, :2].mean(axis=0), [x, y], atol=1e-6)


def test_a_hole_shape_that_does_not_exist_is_named():
    from bimanual.config import load_env_config

    with pytest.raises(ValueError, match="hole_shape must be one of box_ring, prisms"):
        load_env_config("zero_noise", ["scene.hole_adapter.hole_shape=cones"])


def test_pin_has_chamfer_and_tip(cfg):
    v = pin_vertices(cfg.scene.peg_adapter)
    radii = np.round(np.linalg.norm(v[:, :2], axis=1), 6)
    assert set(radii.tolist()) == {0.005, 0.00375, 0.0}
    assert v[:, 2].max() - v[:, 2].min() == pytest.approx(0.020 + 0.0025 + 0.0015)


def test_holes_lie_over_pins_in_the_adapters_frames(sim, cfg):
    assert cfg.scene.hole_adapter.hole_xy == cfg.scene.peg_adapter.pin_xy
    m, d = sim.model, sim.data
    # the ring boxes of flap i are centred on hole i in the holed adapter's body frame
    body = sim.object_body
    for i, (x, y) in enumerate(cfg.scene.hole_adapter.hole_xy):
        ids = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and
               (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").endswith(
                   tuple(f"flap{i}_{j}" for j in range(cfg.scene.hole_adapter.ring_pieces)))]
        centre = m.geom_pos[ids, :2].mean(axis=0)
        assert np.allclose(centre, [x, y], atol=1e-9)


def test_adapter_mass_and_friction_only_grasp(sim, cfg):
    assert sim.model.body_mass[sim.object_body] == pytest.approx(cfg.scene.hole_adapter.mass)
    # no weld or connect constraint: the grasp is friction only
    eq_types = set(sim.model.eq_type.tolist())
    assert eq_types <= {int(mujoco.mjtEq.mjEQ_JOINT)}
    for side in ARMS:
        for g in sim.pad_geoms[side]:
            assert np.allclose(sim.model.geom_size[g], cfg.scene.gripper.pad_half_size)
