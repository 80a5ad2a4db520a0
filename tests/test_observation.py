"""Observation features at hand-built states match hand computations."""
import mujoco
import numpy as np
import pytest

from bimanual.course import OriginalDemo
from bimanual.rotations import quat_mul, yaw_quat
from bimanual.sim import Simulation
from bimanual.task import QuadInsert


@pytest.fixture()
def task(cfg):
    return QuadInsert(Simulation(cfg.scene), cfg, np.random.default_rng(0))


def _demo_with_goal(demo, goal_pos, goal_quat):
    course = demo.course.copy()
    for row in (-2, -1):
        course[row, 0:3], course[row, 3:7] = goal_pos[0], goal_quat[0]
        course[row, 7:10], course[row, 10:14] = goal_pos[1], goal_quat[1]
    return OriginalDemo(demo.seed, course, demo.start_pos, demo.start_quat, demo.lift_height,
                        demo.grasp_state)


def test_goal_rotation_and_position_features(task, demos):
    task.reset(demos[0])
    fp, fq = task.sim.flange_pos(), task.sim.flange_quat()
    goal_q = np.stack([quat_mul(yaw_quat(np.pi / 2), q) for q in fq])
    goal_p = fp + np.array([0.1, 0.2, 0.3])
    obs = task.reset(_demo_with_goal(demos[0], goal_p, goal_q))
    for o in (0, 18):
        # q_goal * q^-1 = yaw 90 deg: matrix columns (0, 1, 0), (-1, 0, 0)
        assert np.allclose(obs[o:o + 6], [0, -1, 1, 0, 0, 0], atol=1e-9)
        assert np.allclose(obs[o + 6:o + 9], [0.1, 0.2, 0.3], atol=1e-12)


def test_cube_root_peg_features(task, demos):
    task.reset(demos[0])
    sim = task.sim
    pp, pq = sim.peg_pose()
    delta = np.array([0.001, -0.008, 0.027])
    a = sim.object_qpos
    sim.data.qpos[a:a + 3] = pp + delta
    sim.data.qpos[a + 3:a + 7] = pq
    mujoco.mj_forward(sim.model, sim.data)
    task._refresh()
    obs = task.observe()
    # pin point (raised 25 mm) minus hole point = (0, 0, 0.025) - delta, then cube root
    expected = np.cbrt(np.array([-0.001, 0.008, -0.002]))
    assert np.allclose(expected, [-0.1, 0.2, -0.1259921], atol=1e-6)
    assert np.allclose(obs[9:12], expected, atol=1e-9)
    assert np.allclose(obs[27:30], expected, atol=1e-9)


def test_force_torque_ewma(task, demos, cfg):
    obs0 = task.reset(demos[0])
    w0 = task.sim.wrench_world()
    assert np.allclose(obs0[12:18], w0[0]) and np.allclose(obs0[30:36], w0[1])
    hold = np.zeros(18)
    hold[[0, 3, 9, 12]] = 1.0
    task.step(hold)
    w1 = task.sim.wrench_world()
    alpha = cfg.task.ewma_alpha
    expected = w0 + alpha * (w1 - w0)
    obs1 = task.observe()
    assert np.allclose(obs1[12:18], expected[0]) and np.allclose(obs1[30:36], expected[1])
    assert not np.allclose(w1, w0)  # the features really moved


def test_reward_by_hand(task, demos, cfg):
    task.reset(demos[0])
    d = task.sim.data
    ref_p, ref_q = demos[0].reference(0)
    total = 0.0
    for i, b in enumerate(task.sim.flange_bodies):
        dp = d.xpos[b] - ref_p[i]
        qc = d.xquat[b] * np.array([1, -1, -1, -1])
        v = quat_mul(ref_q[i], qc)[1:]
        total += (np.exp(-10 * dp ** 2).sum() + np.exp(-10 * v ** 2).sum()) / 6 - 1
    assert task.reward() == pytest.approx(total, abs=1e-12)
    assert -2.0 <= total <= 0.0
