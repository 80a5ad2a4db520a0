"""The batched step (one vectorised task for n simulations) gives exactly the trajectories of
stepping each simulation alone: same observations, rewards, flags and labels, bit for bit."""
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from bimanual import make_env


def _same_streams(batched, singles):
    """Give simulation i of the batch and single env i the same noise stream."""
    streams = np.random.SeedSequence(7).spawn(len(singles))
    again = np.random.SeedSequence(7).spawn(len(singles))
    for noise, s in zip(batched.batch.noises, streams):
        noise.rng = np.random.default_rng(s)
    for env, s in zip(singles, again):
        env.batch.noises[0].rng = np.random.default_rng(s)


@pytest.mark.parametrize("level",
                         ["zero_noise", pytest.param("high_noise", marks=pytest.mark.slow)])
def test_batched_step_equals_single_steps(demos, level):
    n, steps = 3, 120
    kw = dict(demos=demos[:1], horizon=steps, expert_labels=True)
    batched = make_env(level, num_envs=n, seed=0, **kw)
    singles = [make_env(level, seed=0, **kw) for _ in range(n)]
    _same_streams(batched, singles)
    tb = batched.reset()
    ts = [e.reset() for e in singles]
    gen = torch.Generator().manual_seed(0)
    for k in range(steps):
        # the expert's (noisy) labels, perturbed differently per simulation so that their
        # trajectories part; one simulation takes an invalid rotation now and then
        act = tb["expert_action"] + 0.05 * torch.randn(n, 18, generator=gen)
        if k % 25 == 0:
            act[1, :6] = 0.0
        tb = batched.step(TensorDict({"action": act}, [n]))["next"]
        for i, env in enumerate(singles):
            ts[i] = env.step(TensorDict({"action": act[i]}, []))["next"]
        for key in ("observation", "reward", "done", "terminated", "truncated", "success",
                    "unstable", "expert_action"):
            stacked = torch.stack([t[key] for t in ts])
            assert torch.equal(tb[key], stacked), (level, k, key)
    assert batched.counters() == {
        "invalid_rotations": sum(e.counters()["invalid_rotations"] for e in singles),
        "singular_steps": sum(e.counters()["singular_steps"] for e in singles)}
    # and the simulations really went different ways
    obs = tb["observation"]
    assert not torch.equal(obs[0], obs[1]) and not torch.equal(obs[1], obs[2])


def test_finished_simulations_wait_while_the_others_step(demos):
    """A batch where some simulations are done: those hold (reward 0, state untouched) and
    the rest step exactly as they would alone."""
    env = make_env("zero_noise", demos=demos[:1], num_envs=2, seed=0, horizon=30)
    alone = make_env("zero_noise", demos=demos[:1], seed=0, horizon=30)
    env.reset()
    alone.reset()
    hold = torch.zeros(2, 18)
    hold[:, [0, 3, 9, 12]] = 1.0
    env._flags[0, 1] = True  # simulation 0 is finished (truncated) and not reset yet
    frozen = env.batch.sims[0].get_state()
    for _ in range(5):
        out = env.step(TensorDict({"action": hold}, [2]))["next"]
        one = alone.step(TensorDict({"action": hold[1]}, []))["next"]
        assert out["reward"][0].item() == 0.0 and bool(out["done"][0])
        assert torch.equal(out["observation"][1], one["observation"])
        assert torch.equal(out["reward"][1], one["reward"])
    assert np.array_equal(env.batch.sims[0].get_state(), frozen)


@pytest.mark.slow
def test_evaluation_split_over_two_processes(demos):
    """workers=2: the simulations are stepped by two processes, the policy here; the same
    seed gives the same evaluation (env and policy sampling), another seed other episodes;
    the workers' counters come back summed."""
    from algorithms.common.evaluation import scheduled_evaluation
    from algorithms.common.policy import ActingPolicy

    def noisy_hold(obs):  # each rollout's noise from its own stream
        a = 0.01 * policy.streams.step_normal(18)
        a[:, [0, 3, 9, 12]] += 1.0
        return a

    policy = ActingPolicy(noisy_hold, "cpu")
    no_rotation = ActingPolicy(lambda obs: torch.zeros(len(obs), 18), "cpu")
    env = make_env("high_noise", demos=demos, num_envs=4, horizon=25, workers=2, progress=False)
    try:
        assert env.n == 4 and env.observation_spec["observation"].shape[-1] == 36
        a, b = (scheduled_evaluation(env, policy, 0, 0, keep_samples=False) for _ in range(2))
        other = scheduled_evaluation(env, policy, 1, 0, keep_samples=False)
        assert a["returns"] == b["returns"] and a["env_steps"] == 4 * 25
        assert a["returns"] != other["returns"]
        # an all-zero 6-D rotation is invalid: 2 arms x 4 simulations x 25 steps, over 2 workers
        zero = scheduled_evaluation(env, no_rotation, 0, 0, keep_samples=False)
        assert zero["invalid_rotations"] == 2 * 4 * 25
    finally:
        env.close()
    with pytest.raises(ValueError, match="multiple of the workers"):
        make_env("zero_noise", demos=demos, num_envs=3, horizon=5, workers=2, progress=False)


def test_the_env_counts_steps_as_torchrls_step_counter(demos):
    """`step_count=True` (GAIL's training env) gives the key TorchRL's `StepCounter` transform
    would, through episodes that end and auto-reset inside one rollout: same values, dtype and
    shape, and the rest of the rollout unchanged."""
    from torchrl.envs import StepCounter, TransformedEnv

    kw = dict(num_envs=2, demos=demos[:1], horizon=15, seed=3)
    counted = make_env("zero_noise", step_count=True, **kw)
    transformed = TransformedEnv(make_env("zero_noise", **kw), StepCounter())
    assert counted.observation_spec["step_count"] == transformed.observation_spec["step_count"]
    ours, theirs = (env.rollout(40, break_when_any_done=False, auto_reset=True,
                                policy=lambda td: td.set("action", torch.zeros(2, 18)))
                    for env in (counted, transformed))
    assert bool(ours["next", "done"].any())  # the horizon ended episodes mid-rollout
    assert ours["next", "step_count"].max() == 15 and ours["step_count"].min() == 0
    for key in theirs.keys(True, True):
        assert torch.equal(ours[key], theirs[key]), key
