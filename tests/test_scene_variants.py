"""The two scene variants: the values that reach MuJoCo, and how forgiving each grasp is.

`reference` carries the contact and inertial values of the authors' reference implementation;
`realistic` keeps a physically plausible grasp. Their datasets never mix (fingerprints).
"""
import math

import mujoco
import numpy as np
import pytest

from bimanual.config import load_env_config, scene_variants
from bimanual.controller import OperationalSpaceController
from bimanual.demos import config_fingerprint, generate_demos
from bimanual.rotations import quat_conj, quat_mul
from bimanual.scene import ARMS
from bimanual.sim import Simulation

# the reference implementation's values (its MJCF files), per row of docs/task.md's table
REFERENCE = {
    "pads": {"right": ([0.8, 0.8, 10.0], [0.01, 1.0], [0.99, 0.99, 0.01]),
             "left": ([1.8, 1.8, 10.0], [0.004, 1.0], [0.95, 0.99, 0.001])},
    "handle": ([0.9, 0.9, 10.0], [0.01, 1.0], [0.99, 0.99, 0.01]),
    "hole_mass": 0.1132, "hole_inertia": [0.005] * 3,
    "peg_mass": 1.0, "peg_inertia": [0.1] * 3,
    "pin_friction": 1.0,
    "below_sensor_kg": 0.158,
}


def _sim(variant):
    return Simulation(load_env_config("zero_noise", scene=variant).scene)


def test_the_variants_and_the_default():
    assert scene_variants() == ["realistic", "reference"]
    assert load_env_config("zero_noise").scene.variant == "reference"


def test_variants_are_fingerprinted_apart():
    ref, real = (load_env_config("zero_noise", scene=v) for v in ("reference", "realistic"))
    assert config_fingerprint(ref) != config_fingerprint(real)
    assert config_fingerprint(ref, True) != config_fingerprint(real, True)


def test_reference_values_reach_mujoco():
    sim = _sim("reference")
    m = sim.model
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert m.opt.tolerance == pytest.approx(1e-10)
    for side in ARMS:
        friction, solref, solimp = REFERENCE["pads"][side]
        for g in sim.pad_geoms[side]:
            assert m.geom_condim[g] == 4
            assert np.allclose(m.geom_friction[g], friction)
            assert np.allclose(m.geom_solref[g], solref)
            assert np.allclose(m.geom_solimp[g][:3], solimp)
        h = sim.handle_geoms[side]
        friction, solref, solimp = REFERENCE["handle"]
        assert m.geom_condim[h] == 4
        assert np.allclose(m.geom_friction[h], friction)
        assert np.allclose(m.geom_solref[h], solref)
        assert np.allclose(m.geom_solimp[h][:3], solimp)
    # the holed adapter: mass, diagonal inertia at the bottom face's centre
    b = sim.object_body
    assert m.body_mass[b] == pytest.approx(REFERENCE["hole_mass"])
    assert np.allclose(m.body_inertia[b], REFERENCE["hole_inertia"])
    assert np.allclose(m.body_ipos[b], 0.0)
    # the peg adapter: a free 1 kg body that rests on the floor
    p = sim.peg_body
    frame = m.body_parentid[p]  # the attachment frame carries the joint
    joints = [j for j in range(m.njnt) if m.jnt_bodyid[j] in (p, frame)]
    assert [m.jnt_type[j] for j in joints] == [mujoco.mjtJoint.mjJNT_FREE]
    assert m.body_mass[p] == pytest.approx(REFERENCE["peg_mass"])
    assert np.allclose(m.body_inertia[p], REFERENCE["peg_inertia"])
    pins = [g for g in range(m.ngeom) if m.geom_bodyid[g] == p]
    assert np.allclose(m.geom_friction[pins, 0], REFERENCE["pin_friction"])
    ring = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b
            and (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").split("/")[-1].startswith("flap")]
    assert len(ring) >= 64 and np.allclose(m.geom_friction[ring, 0], 1.0)
    # the mass below each wrist sensor (the gripper's subtree)
    for site in sim.ft_sites:
        assert m.body_subtreemass[m.site_bodyid[site]] == pytest.approx(
            REFERENCE["below_sensor_kg"], abs=0.005)


def test_realistic_values_reach_mujoco():
    sim = _sim("realistic")
    m = sim.model
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    for side in ARMS:
        for g in sim.pad_geoms[side]:
            assert np.allclose(m.geom_friction[g], [1.0, 0.02, 0.001])
        assert m.geom_condim[sim.handle_geoms[side]] == 3
    b = sim.object_body
    bx, by, bz = load_env_config("zero_noise", scene="realistic").scene.hole_adapter.bar_size
    assert m.body_inertia[b][0] == pytest.approx(0.113 * (by ** 2 + bz ** 2) / 12, rel=1e-6)
    assert m.body_weldid[sim.peg_body] == 0  # welded to the world
    for site in sim.ft_sites:
        assert m.body_subtreemass[m.site_bodyid[site]] == pytest.approx(0.702, abs=1e-3)


def test_free_peg_adapter_rests_on_the_floor():
    sim = _sim("reference")
    z0 = sim.peg_pose()[0][2]
    sim.step(300)  # about a second
    pos, quat = sim.peg_pose()
    assert abs(pos[2] - z0) < 2e-4  # it neither sinks nor falls through the floor
    assert np.allclose(pos[:2], [0.1, 0.7], atol=1e-4)


def turn_torque(variant, seed, degrees=10.0, rate=1.0, limit=12.0):
    """The torque about the bar's long axis (N m, ramped at `rate` per second) at which the
    held adapter has turned `degrees` relative to a flange, the OSC holding fixed targets."""
    cfg = load_env_config("zero_noise", scene=variant)
    sim = Simulation(cfg.scene)
    osc = OperationalSpaceController(sim, cfg.controller)
    sim.set_state(generate_demos(cfg, [seed], progress=False)[0].grasp_state)
    tp, tq = sim.flange_pos(), sim.flange_quat()

    def relative():
        return np.stack([quat_mul(quat_conj(f), sim.object_pose()[1]) for f in sim.flange_quat()])

    start = relative()
    axis = np.empty(9)
    steps = int(limit / rate / sim.control_dt)
    for k in range(steps):
        torque = rate * k * sim.control_dt
        mujoco.mju_quat2Mat(axis, sim.object_pose()[1])
        sim.data.xfrc_applied[sim.object_body, 3:] = torque * axis.reshape(3, 3)[:, 1]
        osc.compute(tp, tq)
        sim.set_gripper_force(cfg.scene.gripper.close_force)
        sim.step()
        turned = [2 * math.degrees(math.acos(min(1.0, abs(float(np.dot(a, b))))))
                  for a, b in zip(start, relative())]
        if max(turned) > degrees:
            return torque
    return math.inf


@pytest.mark.slow
def test_the_reference_grasp_resists_turning_more():
    ref, real = turn_torque("reference", 0), turn_torque("realistic", 0)
    print(f"torque that turns the adapter 10 deg in the grasp: reference {ref:.2f} N m, "
          f"realistic {real:.2f} N m")
    assert 0.3 < real < 3.0
    assert ref > 2.0 * real


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["reference", "realistic"])
def test_an_imported_course_runs_in_each_variant(variant, demos):
    """A course recorded elsewhere (here: in the default scene) gets its start state by a
    pick-up in this variant, and the expert inserts along it."""
    from bimanual.course import OriginalDemo
    from bimanual.expert import PathInsertionExpert, WaypointExpert, expert_episode
    from bimanual.task import QuadInsert

    cfg = load_env_config("zero_noise", scene=variant)
    d = demos[0]
    imported = OriginalDemo(d.seed, d.course, d.start_pos, d.start_quat, d.lift_height)
    sim = Simulation(cfg.scene)
    done = WaypointExpert(sim, cfg).complete(imported)
    assert np.array_equal(done.course, d.course) and done.grasp_state is not None
    task = QuadInsert(sim, cfg, np.random.default_rng(0))
    ep = expert_episode(task, PathInsertionExpert(task), done, cfg.task.eval_horizon)
    assert ep["success"], (variant, ep["length"])


@pytest.mark.slow
def test_make_env_takes_the_scene(demos):
    from bimanual import make_env

    env = make_env("high_noise", scene="realistic", num_envs=2, overrides=["num_start_states=1"],
                   progress=False)
    assert env.cfg.scene.variant == "realistic" and env.cfg.name == "high_noise"
    assert env.reset()["observation"].shape == (2, 36)
    with pytest.raises(ValueError, match="made in another scene variant"):
        make_env("zero_noise", scene="realistic", demos=demos)  # start states of the reference
    with pytest.raises(ValueError, match="unknown scene 'nope'; valid ones: realistic, reference"):
        make_env("zero_noise", scene="nope", demos=demos)


@pytest.mark.slow
def test_the_insertion_margin_study_seats_an_unbiased_insertion_in_both_geometries(tmp_path):
    """`python -m sweeps.insertion_margin` on one start: the expert's own insertion seats in
    both hole geometries, and a record says so; a negative bias is refused with its name."""
    import json
    import subprocess
    import sys

    from helpers import ROOT

    out = tmp_path / "margin.json"
    r = subprocess.run([sys.executable, "-m", "sweeps.insertion_margin", "demos=1", "biases=[0.0]",
                        f"out={out}", "progress=false"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads(out.read_text())
    for name in ("box_ring", "prisms"):
        g = rec["geometries"][name]
        assert g["biases"][0]["seated"] == 1 and g["margin"] == 0.0
    bad = subprocess.run([sys.executable, "-m", "sweeps.insertion_margin", "biases=[-0.1]",
                          f"out={tmp_path / 'bad.json'}"], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode != 0 and "biases=[-0.1] must be" in bad.stderr
    assert not (tmp_path / "bad.json").exists()
