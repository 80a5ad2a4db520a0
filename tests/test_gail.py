"""GAIL: the discriminator, the learned reward's sign, no termination bias, TRPO wiring."""
import numpy as np
import pytest
import torch

from algorithms.config import AlgoConfigError, algo_config
from algorithms.gail import (Discriminator, GaussianActor, absorbing_charge,
                             discriminator_loss, learned_rewards)


def _toy(n=1000, seed=0):
    w = torch.randn(36, 18, generator=torch.Generator().manual_seed(123)) / 6  # the expert
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, 36, generator=g)
    expert = torch.tanh(obs @ w)
    random = torch.rand(n, 18, generator=g) * 2 - 1
    return obs, expert, random


def _trained_discriminator(steps=200):
    torch.manual_seed(0)
    obs, expert, random = _toy()
    disc = Discriminator(36, 18, [64, 64], "relu")
    disc.norm.fit(torch.cat([torch.cat([obs, expert], -1), torch.cat([obs, random], -1)]))
    opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
    for _ in range(steps):
        loss = discriminator_loss(disc(obs, expert), disc(obs, random), 0.001)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return disc


def test_discriminator_separates_expert_from_random_actions():
    disc = _trained_discriminator()
    obs, expert, random = _toy(500, seed=1)  # held-out pairs from the same expert
    with torch.no_grad():
        acc = 0.5 * ((disc(obs, expert) > 0).float().mean() + (disc(obs, random) < 0).float().mean())
    assert acc > 0.9, float(acc)


def test_an_untrained_discriminator_is_undecided():
    obs, expert, _ = _toy(10)
    disc = Discriminator(36, 18, [64, 64], "relu")
    assert torch.equal(disc(obs, expert), torch.zeros(10))  # zero-initialised logit


def test_reward_is_near_zero_for_expert_like_and_very_negative_otherwise():
    disc = _trained_discriminator()
    actor = GaussianActor(36, 18, [16], "tanh")
    obs, expert, random = _toy(500, seed=1)
    cfg = algo_config("gail", policy_entropy=0.0)
    no = torch.zeros(500, dtype=torch.bool)
    t = torch.ones(500, dtype=torch.long)
    r_expert, _ = learned_rewards(disc, actor, obs, expert, no, t, 1600, cfg)
    r_random, _ = learned_rewards(disc, actor, obs, random, no, t, 1600, cfg)
    assert (r_expert <= 0).all() and (r_random <= 0).all()  # log sigmoid < 0
    assert r_expert.median() > -0.3 and r_random.median() < -2.0, (r_expert.median(), r_random.median())


def test_divergence_never_pays_more_than_surviving():
    """Same first k steps; one trajectory diverges at k, the other survives to the horizon
    with any rewards >= the batch's worst: its discounted return is never lower."""
    gamma, horizon, k = 0.995, 200, 20
    g = torch.Generator().manual_seed(0)
    r = -torch.rand(horizon, generator=g) * 3  # learned rewards are negative
    r_min = float(r.min())
    disc_w = gamma ** torch.arange(horizon, dtype=torch.float64)
    survived = float((disc_w * r.double()).sum())
    diverged_r = r[:k].clone()
    diverged_r[-1] += absorbing_charge(r_min, torch.tensor(horizon - k), gamma)
    diverged = float((disc_w[:k] * diverged_r.double()).sum())
    assert diverged <= survived + 1e-6
    # and without the charge, diverging would have paid (the bias the rule removes)
    assert float((disc_w[:k] * r[:k].double()).sum()) > survived
    # the charge equals keeping r_min for every remaining step
    kept = float((disc_w[k:] * r_min).sum())
    assert float(absorbing_charge(r_min, torch.tensor(horizon - k), gamma)) * gamma ** (k - 1) == \
        pytest.approx(kept, rel=1e-5)


def test_learned_rewards_charge_only_the_diverged_step():
    obs, expert, _ = _toy(4)
    disc = Discriminator(36, 18, [8], "relu")
    actor = GaussianActor(36, 18, [8], "tanh")
    cfg = algo_config("gail", policy_entropy=0.0)
    unstable = torch.tensor([False, True, False, False])
    t = torch.tensor([1, 10, 3, 4])
    r, info = learned_rewards(disc, actor, obs, expert, unstable, t, 100, cfg)
    base = float(np.log(0.5))  # zero logit
    assert r[0] == pytest.approx(base) and r[2] == pytest.approx(base)
    assert r[1] == pytest.approx(base + float(absorbing_charge(base, torch.tensor(90), 0.995)))


@pytest.mark.parametrize("key,value,msg", [
    ("max_kl", 0.0, "algo.max_kl"), ("gamma", 1.5, "algo.gamma"), ("gamma", 0.0, "algo.gamma"),
    ("lam", -0.1, "algo.lam"), ("rollouts_per_iteration", 3, "multiple of algo.workers"),
])
def test_bad_gail_settings_fail_naming_the_key(key, value, msg):
    with pytest.raises(AlgoConfigError, match=msg):
        algo_config("gail", **{key: value})


def _gail(demos, cfg, horizon=30, **over):
    import functools

    from helpers import context, make

    from algorithms.bench import SyntheticDataset
    from bimanual import make_env

    def env_factory(n, expert_labels=False):
        return functools.partial(make_env, cfg, num_envs=n, horizon=horizon, demos=demos,
                                 expert_labels=expert_labels, progress=False)

    settings = dict(iterations=2, rollouts_per_iteration=2, workers=1, policy_hidden=[32],
                    vf_hidden=[16], disc_hidden=[16])
    ctx = context(SyntheticDataset(n_eps=2, length=50), env_factory=env_factory,
                  train_horizon=horizon)
    return make("gail", dict(settings, **over), ctx)


@pytest.mark.slow
def test_gail_iteration_learns_and_resumes_exactly(demos, cfg):
    import io

    a = _gail(demos, cfg)
    logs = []
    a.ctx.log = lambda m, s: logs.append(m)
    try:
        a.train_until(1)
        assert logs[0]["train/trpo_accepted"] == 1.0 and 0 < logs[0]["train/kl"] <= 0.01 * 1.01
        assert logs[0]["collect/env_steps_per_s"] > 0
        saved = io.BytesIO()
        torch.save(a.state_dict(), saved)
        saved.seek(0)
        b = _gail(demos, cfg)
        try:
            b.load_state_dict(torch.load(saved, weights_only=True))
            for algo in (a, b):
                torch.manual_seed(0)
                algo.train_until(2)
            for m, n in ((a.actor, b.actor), (a.disc, b.disc), (a.value, b.value)):
                assert all(torch.equal(p, q) for p, q in zip(m.state_dict().values(),
                                                             n.state_dict().values()))
        finally:
            b.close()
    finally:
        a.close()
