"""The TorchRL environment: specs, batching, determinism, bad input, divergence."""
import functools

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from bimanual import make_env
from bimanual.expert import PathInsertionExpert
from bimanual.task import QuadInsertTask, Status


@pytest.fixture(scope="module")
def env(demos):
    return make_env("zero_noise", demos=demos, seed=0, horizon=50)


def _hold_action(batch=()):
    a = torch.zeros(*batch, 18)
    a[..., [0, 3, 9, 12]] = 1.0  # identity rotations, zero velocity
    return a


def test_specs_single_and_batched(env, demos):
    check_env_specs(env)
    batched = make_env("high_noise", demos=demos, seed=0, num_envs=3, horizon=20)
    check_env_specs(batched)
    td = batched.rollout(5)
    assert td.shape == (3, 5) and td["next", "observation"].shape == (3, 5, 36)


def test_rollout_gives_the_real_task(env):
    td = env.rollout(10)
    assert td["observation"].shape == (10, 36) and td["action"].shape == (10, 18)
    assert torch.isfinite(td["next", "observation"]).all()
    assert torch.isfinite(td["next", "reward"]).all()
    # the holed adapter is held in the air above the floor at the start
    op, _ = env.tasks[0].sim.object_pose()
    assert op[2] > 0.05


@pytest.mark.slow
def test_serial_and_parallel_envs(demos):
    make = functools.partial(make_env, "zero_noise", demos=demos, horizon=20)
    for penv in (SerialEnv(2, make), ParallelEnv(2, make)):
        td = penv.rollout(4, break_when_any_done=False)
        assert td.shape == (2, 4)
        penv.close()


def test_same_seed_same_episode(demos):
    out = []
    for _ in range(2):
        e = make_env("high_noise", demos=demos, seed=7, horizon=30)
        torch.manual_seed(0)
        td = e.rollout(15)  # random actions from the spec, seeded by torch
        out.append(td)
    assert torch.equal(out[0]["next", "observation"], out[1]["next", "observation"])
    e = make_env("high_noise", demos=demos, seed=8, horizon=30)
    torch.manual_seed(0)
    other = e.rollout(15)
    assert not torch.equal(out[0]["next", "observation"], other["next", "observation"])


def test_expert_succeeds_through_the_env(demos):
    e = make_env("zero_noise", demos=demos, seed=0)
    task = e.tasks[0]
    expert = PathInsertionExpert(task)
    td = e.reset()
    expert.reset()
    total = 0.0
    for _ in range(2400):
        td["action"] = torch.tensor(expert.act(), dtype=torch.float32)
        td = e.step(td)
        total += float(td["next", "reward"])
        if td["next", "done"]:
            break
        td = td["next"]
    assert bool(td["next", "success"]) and bool(td["next", "terminated"])
    assert total > 40  # 100 bonus minus the shaped tracking cost


def test_time_limit_truncates(env):
    td = env.reset()
    for _ in range(50):
        td["action"] = _hold_action()
        td = env.step(td)
        if td["next", "done"]:
            break
        td = td["next"]
    assert bool(td["next", "truncated"]) and not bool(td["next", "terminated"])
    assert env.tasks[0].t == 50


@pytest.mark.parametrize("bad", [torch.zeros(17), torch.full((18,), float("nan")),
                                 torch.full((18,), float("inf"))])
def test_bad_action_is_rejected_before_physics(env, bad):
    env.reset()
    state = env.tasks[0].sim.get_state()
    with pytest.raises(ValueError, match="action"):
        env._step(TensorDict({"action": bad}, []))
    assert np.array_equal(state, env.tasks[0].sim.get_state())


def test_all_zero_rotation_maps_to_identity_and_is_counted(env):
    env.reset()
    task = env.tasks[0]
    before = task.invalid_rotations
    env.step(TensorDict({"action": torch.zeros(18)}, []))
    assert task.invalid_rotations == before + 2
    assert np.array_equal(task.batch.last_error[0].reshape(2, 2, 3)[:, 1], np.zeros((2, 3)))


def test_unknown_noise_level_names_the_valid_ones():
    with pytest.raises(ValueError, match="high_noise, low_noise, zero_noise"):
        make_env("medium_noise")


def test_divergence_ends_the_episode_and_reset_is_clean(env):
    env.reset()
    sim = env.tasks[0].sim
    sim.data.qvel[:] = np.nan
    td = env.step(TensorDict({"action": _hold_action()}, []))
    assert bool(td["next", "unstable"]) and bool(td["next", "terminated"])
    assert torch.isfinite(td["next", "observation"]).all()
    td = env.reset()
    assert not bool(td["unstable"]) and np.isfinite(sim.data.qpos).all()
    td = env.step(td.set("action", _hold_action()))
    assert not bool(td["next", "unstable"])


def test_composer_task_runs(cfg, demos):
    from dm_control import composer

    task = QuadInsertTask(cfg, demos, horizon=5)
    denv = composer.Environment(task, random_state=0, strip_singleton_obs_buffer_dim=True)
    ts = denv.reset()
    assert ts.observation["observation"].shape == (36,)
    a = np.zeros(18)
    a[[0, 3, 9, 12]] = 1.0
    steps = 0
    while not ts.last():
        ts = denv.step(a)
        steps += 1
    assert steps == 5 and np.isfinite(ts.reward)
    assert ts.discount == 1.0  # truncated at the horizon: not terminal
    # termination and discount are the task's status: success (or divergence) is terminal
    task._logic.success = True
    assert task.should_terminate_episode(denv.physics) and task.get_discount(denv.physics) == 0.0


def test_env_flags_are_the_task_status(demos):
    env = make_env("zero_noise", demos=demos, seed=0, num_envs=2, horizon=3)
    td = env.reset()
    for _ in range(3):
        td = env.step(td.set("action", _hold_action((2,))))
        for i, task in enumerate(env.tasks):
            status = task.status(env.horizon)
            assert [bool(td["next", k][i]) for k in Status._fields] == list(status)
            assert bool(td["next", "done"][i]) == (status.terminated or status.truncated)
        td = env.step_mdp(td)
    assert status == Status(terminated=False, truncated=True, success=False, unstable=False)


def test_render_rgb(env):
    env.reset()
    img = env.render(width=64, height=48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 0
