"""A rollout's random draws are its own: rollout i of an evaluation is the same episode, bit for
bit, whether 4 or 10 rollouts run together, in one process or split over two (its start, its
noise and its policy's samples all come from streams of (seed, purpose, k, i))."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from algorithms.bench import SyntheticDataset
from algorithms.common.base import Context, build
from algorithms.config import algo_config
from algorithms.common.evaluation import scheduled_evaluation
from bimanual import make_env
from bimanual.config import load_env_config
from bimanual.seeding import RolloutStreams, row_seeds

ROOT = Path(__file__).resolve().parents[1]
HORIZON = 12
TINY = {  # small networks, every stochastic acting path on
    "bc": dict(hidden=[16]),
    "dagger": dict(hidden=[16]),
    "gail": dict(policy_hidden=[16], vf_hidden=[16], disc_hidden=[16], deterministic_eval=False),
    "act": dict(hidden=32, heads=2, ff=64),  # z = 0 and no dropout: only the env draws
    "diffusion": dict(down_dims=[8, 16], groups=4, step_dim=8, diffusion_steps=6,
                      inference="ddpm"),
    "ibc": dict(width=16, depth=2, inference_samples=8, inference_langevin_steps=4),
}


def _algo(name: str):
    cfg = algo_config(name, "smoke", **TINY[name])
    data = SyntheticDataset(n_eps=3, length=30)
    ctx = Context(dataset=data, obs_dim=36, act_dim=18, seed=0, train_horizon=HORIZON)
    return build(cfg, ctx)


@pytest.fixture(scope="module")
def high_noise():
    return load_env_config("high_noise")


def _evaluate(algo, env_cfg, demos, n, workers=1):
    env = make_env(env_cfg, num_envs=n, horizon=HORIZON, demos=demos, progress=False,
                   workers=workers)
    try:
        return scheduled_evaluation(env, algo.acting_policy(), run_seed=3, k=1)
    finally:
        env.close()


def _first(ev, m):
    s = ev["samples"]
    keep = s["rollout"] < m
    return s["observation"][keep], s["action"][keep], s["rollout"][keep]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bc", "dagger", "gail", "act", "diffusion", "ibc"])
def test_first_rollouts_do_not_depend_on_the_batch(name, high_noise, demos):
    algo = _algo(name)
    ten = _evaluate(algo, high_noise, demos, 10)
    four = _evaluate(algo, high_noise, demos, 4)
    assert ten["returns"][:4] == four["returns"]
    assert ten["lengths"][:4] == four["lengths"]
    for a, b in zip(_first(ten, 4), _first(four, 4)):
        assert np.array_equal(a, b)
    # and the rollouts' first actions differ from each other: no draw is shared between them
    first = ten["samples"]["action"][:10]
    assert len({row.tobytes() for row in first}) == 10


@pytest.mark.slow
def test_a_split_batch_draws_what_one_process_draws(high_noise, demos):
    algo = _algo("bc")
    one = _evaluate(algo, high_noise, demos, 4)
    split = _evaluate(algo, high_noise, demos, 4, workers=2)
    assert one["returns"] == split["returns"] and one["lengths"] == split["lengths"]
    for a, b in zip(_first(one, 4), _first(split, 4)):
        assert np.array_equal(a, b)


def test_rollout_streams_are_per_row_and_reproducible():
    seeds = row_seeds(7, 5)
    assert seeds[:3] == row_seeds(7, 3)  # rollout i's seed does not depend on n
    assert len(set(seeds)) == 5 and row_seeds(8, 5) != seeds
    assert row_seeds(seeds, 5) == seeds
    with pytest.raises(ValueError, match="3 rollout seeds given for a batch of 5"):
        row_seeds(seeds[:3], 5)
    many, few = RolloutStreams(seeds), RolloutStreams(seeds[:2])
    a, b = many.normal(3), few.normal(3)
    assert a.shape == (5, 3) and torch.equal(a[:2], b)
    # a sequence is the draws one after another, each rollout on its own generator
    s1, s2 = RolloutStreams(seeds[:2]), RolloutStreams(seeds[:2])
    seq = s1.normal_sequence(3, 2, 4)
    steps = torch.stack([s2.normal(2, 4) for _ in range(3)], 1)
    assert seq.shape == (2, 3, 2, 4) and torch.equal(seq, steps)
    # step draws: handed out a block at a time, each rollout's from its own stream
    s1, s2 = RolloutStreams(seeds), RolloutStreams(seeds[:2])
    steps = [s1.step_normal(3) for _ in range(RolloutStreams.STEP_BLOCK + 2)]
    assert all(torch.equal(a[:2], s2.step_normal(3)) for a in steps)
    assert len({tuple(a[0].tolist()) for a in steps}) == len(steps)  # a new draw every step
    u = RolloutStreams(seeds).uniform(-1.1, 1.1, 100)
    assert u.shape == (5, 100) and float(u.min()) >= -1.1 and float(u.max()) < 1.1
    with pytest.raises(ValueError, match="reset for 5 rollouts but is asked for 4"):
        many.check(4)
