"""Implicit BC: the Langevin sampler, greedy argmin inference, InfoNCE learning a toy
function, the observation history of training pairs and of the acting policy, the demo
count, bad settings, and an exact checkpoint round trip."""
import dataclasses
import io

import numpy as np
import pytest
import torch
from helpers import Actor, context, make, repeated_actions
from tensordict import TensorDict
from torch import nn

from algorithms.config import AlgoConfigError, algo_config
from algorithms.ibc import IBC, langevin, step_sizes
from bimanual.seeding import RolloutStreams, row_seeds

TINY = dict(iterations=4, batch_size=16, depth=2, width=32, counter_examples=4, langevin_steps=3,
            inference_samples=8, inference_langevin_steps=3, log_every=2)


@pytest.fixture(autouse=True)
def _one_thread(one_thread):
    """Training tests run on one thread from a fixed global seed (see conftest)."""


class EpisodesDataset:
    """Episodes of the given lengths; observation row i is i + 1 on every coordinate (so a
    pair's rows identify the transitions), random actions."""

    def __init__(self, lengths=(5, 7, 4), obs_dim=3, act_dim=2):
        n = sum(lengths)
        g = torch.Generator().manual_seed(0)
        self.data = TensorDict({
            "observation": (torch.arange(n, dtype=torch.float32) + 1)[:, None].repeat(1, obs_dim),
            "action": torch.rand(n, act_dim, generator=g) * 2 - 1,
            "episode": torch.repeat_interleave(torch.arange(len(lengths)), torch.tensor(lengths)),
        }, [n])


class ToyFunctionDataset:
    """Smooth 1-D trajectories x(t) in [-1, 1]; observation [x, x^2], action
    [sin(2.5 x), x^2 - 0.5]: a deterministic function of the current observation."""

    def __init__(self, n_eps=16, length=50):
        g = torch.Generator().manual_seed(0)
        t = torch.arange(length, dtype=torch.float32)
        x = torch.cat([torch.sin(0.07 * t * (1 + e % 3) + 6.283 * torch.rand(1, generator=g))
                       for e in range(n_eps)])
        self.data = TensorDict({"observation": torch.stack([x, x ** 2], 1),
                                "action": torch.stack([torch.sin(2.5 * x), x ** 2 - 0.5], 1),
                                "episode": torch.arange(n_eps).repeat_interleave(length)},
                               [n_eps * length])


# ------------------------------------------------------------------------------ sampler
def test_step_size_schedule_decays_polynomially():
    s = step_sizes(algo_config("ibc"), 100)
    assert len(s) == 100 and s[0] == pytest.approx(0.1) and s[-1] == pytest.approx(1e-5)
    # power 2: half way the decayed part is a quarter of its start
    assert step_sizes(algo_config("ibc"), 101)[50] == pytest.approx((0.1 - 1e-5) * 0.25 + 1e-5)
    assert all(a > b for a, b in zip(s, s[1:]))


def test_langevin_moves_samples_downhill_on_a_quadratic():
    """E(a) = |a - c|^2 in 18-D; the paper's chain (100 steps, 0.1 -> 1e-5, noise 1) from
    512 uniform samples in the box [-1.1, 1.1]."""
    cfg = algo_config("ibc")
    g = torch.Generator().manual_seed(0)
    c = torch.rand(18, generator=g) - 0.5
    a0 = -1.1 + 2.2 * torch.rand(512, 18, generator=g)

    def energy(a):
        return ((a - c) ** 2).sum(-1)

    a = langevin(energy, a0, cfg, 100, -1.1, 1.1, torch.Generator().manual_seed(1))
    e0, e1, err = float(energy(a0).mean()), float(energy(a).mean()), (a - c).abs()
    print(f"mean energy {e0:.3f} -> {e1:.3f}; |a - c| mean {err.mean():.4f} max {err.max():.3f}")
    # measured: 8.43 -> 0.246 (34x), |a - c| mean 0.094 (the noise's spread: the chain's
    # stationary std is about sqrt(step / 2), still ~0.1 when the step has decayed to 0.02);
    # a chain climbing the energy ends at 24.5, one that ignores it stays at ~8
    assert e1 < e0 / 20
    assert float(err.mean()) < 0.15
    assert a.min() >= -1.1 and a.max() <= 1.1 and not a.requires_grad
    # without noise the drift alone contracts |a - c| by prod(1 - step) ~ e^-3.4
    quiet = langevin(energy, a0, dataclasses.replace(cfg, langevin_noise=0.0), 100, -1.1, 1.1,
                     torch.Generator().manual_seed(1))
    print(f"noise-free |a - c| max {(quiet - c).abs().max():.4f}")  # measured 0.056
    assert float((quiet - c).abs().max()) < 0.1


class TwoWells(nn.Module):
    """Energy over [obs features, action] in normalised units: a deep well at a target read
    from the current observation's features and a shallower one at -0.4 (offset 0.5)."""

    def __init__(self, act_dim):
        super().__init__()
        self.act_dim = act_dim
        self.seen = []

    def target(self, obs):
        return 0.6 * torch.tanh(obs[:, -self.act_dim:])

    def forward(self, obs, action):
        self.seen.append(obs.detach().clone())
        deep = ((action - self.target(obs)) ** 2).sum(-1)
        shallow = ((action + 0.4) ** 2).sum(-1) + 0.5
        return torch.minimum(deep, shallow)


def test_greedy_inference_returns_the_minimum_of_each_rows_energy():
    ds = EpisodesDataset(lengths=(20, 20), obs_dim=3, act_dim=2)
    ds.data["observation"] = torch.randn(40, 3, generator=torch.Generator().manual_seed(2))
    algo = make("ibc", dict(TINY, inference_samples=256, inference_langevin_steps=100), context(ds))
    algo.model = TwoWells(2)
    obs = ds.data["observation"][:6]
    window = obs.unsqueeze(1).repeat(1, 2, 1)
    target = algo.model.target(algo.features(window))
    algo.streams = RolloutStreams(row_seeds(0, len(window)))
    out = algo.predict(window)
    err = (algo.act_norm(out) - target).abs()
    print(f"|argmin - target| (normalised) mean {err.mean():.4f} max {err.max():.4f}")
    # measured: mean 0.006, max 0.022 (the best of 256 chains that end inside the deep well);
    # an argmax, a gather from the wrong row or a chain that never moved misses by > 0.3
    assert float(err.max()) < 0.06
    # the chain saw each observation repeated for its samples, all rows in one tensor
    assert algo.model.seen[0].shape == (6 * 256, 6)


def test_heldout_energy_gap_tells_a_missed_basin_from_a_model_that_prefers_another_action():
    """The expert action at the well's minimum: nothing the sampler finds has lower energy
    (gap <= 0). The expert action at a corner of the box, far from both wells: the sampler's
    choice is lower on every row (gap > 0), the model prefers another action."""
    from algorithms.common.chunking import window_indices

    ds = EpisodesDataset(lengths=(20, 20), obs_dim=3, act_dim=2)
    ds.data["observation"] = torch.randn(40, 3, generator=torch.Generator().manual_seed(2))
    algo = make("ibc", dict(TINY, inference_samples=256, inference_langevin_steps=100), context(ds))
    algo.model = TwoWells(2)
    rows = torch.arange(0, 40, 5)
    obs_idx, _ = window_indices(ds.data["episode"], 2, 1)
    features = algo.features(ds.data["observation"][obs_idx[rows]])
    for expert, below in ((algo.act_norm.inverse(algo.model.target(features)), 0.0),
                          (algo.act_norm.inverse(torch.ones(len(rows), 2)), 1.0)):
        data = ds.data.clone()
        data["action"][rows] = expert
        with torch.no_grad():
            out = algo.heldout(data, rows, RolloutStreams(row_seeds(0, len(rows))),
                               torch.Generator().manual_seed(0))
        assert out["argmin_below_expert"] == below
        assert (out["energy_gap"] > 0.1) if below else (out["energy_gap"] <= 0.0)


@pytest.mark.parametrize("budget", ["paper", "cpu", "smoke"])
def test_one_chain_length_drives_training_negatives_and_acting(budget):
    """As in the reference: no budget trains against shorter chains than it acts with."""
    cfg = algo_config("ibc", budget)
    assert cfg.inference_langevin_steps is None
    assert cfg.acting_chain_steps == cfg.langevin_steps
    assert algo_config("ibc", budget, inference_langevin_steps=7).acting_chain_steps == 7


def test_heldout_infonce_is_measured_against_the_acting_chain():
    """With the chains' lengths apart, `loss` is the InfoNCE against acting-length negatives
    (the same number as a model whose one chain has that length, from the same draws) and
    `loss_training_chain` the one against training's; with one length, there is one number."""
    ds = EpisodesDataset(lengths=(20, 20), obs_dim=3, act_dim=2)
    rows = torch.arange(0, 40, 5)

    def heldout(**settings):
        torch.manual_seed(0)
        algo = make("ibc", dict(TINY, **settings), context(ds))  # untrained: the same weights
        with torch.no_grad():
            return algo.heldout(ds.data, rows, RolloutStreams(row_seeds(0, len(rows))),
                                torch.Generator().manual_seed(0))

    apart = heldout(langevin_steps=2, inference_langevin_steps=30)
    one = heldout(langevin_steps=30, inference_langevin_steps=None)
    assert "loss_training_chain" not in one
    assert apart["loss"] == one["loss"]
    assert apart["loss_training_chain"] != apart["loss"]


# ----------------------------------------------------------------------------- learning
@pytest.mark.slow
def test_infonce_learns_a_toy_function():
    ds = ToyFunctionDataset()
    cfg = dict(iterations=300, batch_size=64, lr=1e-3, depth=2, width=64, counter_examples=16,
               langevin_steps=20, inference_samples=64, inference_langevin_steps=50, log_every=50)
    logs = []
    algo = make("ibc", cfg, context(ds, lambda m, s: logs.append(m)))
    assert isinstance(algo, IBC)
    obs, act = ds.data["observation"], ds.data["action"]
    probe = torch.arange(0, len(obs), 7)  # a spread of states over all episodes
    window = obs[probe].unsqueeze(1).repeat(1, 2, 1)

    def mae():
        algo.streams = RolloutStreams(row_seeds(0, len(window)))
        return float((algo.predict(window) - act[probe]).abs().mean())

    untrained = mae()
    algo.train_until(algo.total_steps)
    trained = mae()
    baseline = float((act.mean(0) - act).abs().mean())
    print(f"IBC MAE {trained:.4f} untrained {untrained:.4f} mean-baseline {baseline:.4f}; "
          f"nce {logs[0]['train/nce']:.3f} -> {logs[-1]['train/nce']:.3f}")
    assert len(logs) == cfg["iterations"] // cfg["log_every"] and algo.step == cfg["iterations"]
    assert {"train/nce", "train/penalty", "train/grad_norm", "train/lr"} <= set(logs[-1])
    assert logs[-1]["train/lr"] == pytest.approx(1e-3 * 0.99 ** (cfg["iterations"] / 100), rel=1e-6)
    # measured: MAE 0.014 (threshold 0.06); untrained 0.80, mean-action baseline 0.52;
    # a flipped energy sign (softmax over +E) or a wrong label index learns the opposite
    assert trained < 0.06
    assert trained < 0.3 * baseline and trained < 0.3 * untrained


# -------------------------------------------------------------------- data and history
def test_training_pairs_are_the_previous_observation_within_each_episode():
    ds = EpisodesDataset(lengths=(5, 7, 4))
    algo = make("ibc", TINY, context(ds))
    pairs = algo.buffer[:len(algo.buffer)]
    assert len(algo.buffer) == len(ds.data) == 16  # one pair per transition, no more
    rows = pairs["obs_window"][:, :, 0].long() - 1  # (16, 2): rows [t-1, t]
    expected_prev = torch.tensor([0, 0, 1, 2, 3, 5, 5, 6, 7, 8, 9, 10, 12, 12, 13, 14])
    assert rows[:, 1].tolist() == list(range(16))
    assert rows[:, 0].tolist() == expected_prev.tolist()  # first repeated at each start
    assert torch.equal(pairs["action"], ds.data["action"])


def test_it_trains_on_the_given_demos_only():
    """train.py hands the first N demos as ctx.dataset; every training pair comes from them."""
    full = EpisodesDataset(lengths=(6, 5, 8, 7, 9))
    for n_demos in (1, 3, 5):
        cut = EpisodesDataset(lengths=(6, 5, 8, 7, 9)[:n_demos])
        algo = make("ibc", TINY, context(cut))
        assert len(algo.buffer) == len(cut.data)
        seen = algo.buffer[:len(algo.buffer)]["obs_window"][:, :, 0].long() - 1
        assert int(seen.max()) == len(cut.data) - 1 < len(full.data)
        # the normalisers are fitted on the same demos
        assert torch.allclose(algo.obs_norm.mean, cut.data["observation"].mean(0))


def test_acting_policy_keeps_the_previous_observation_per_rollout():
    ds = EpisodesDataset(lengths=(20, 20), obs_dim=3, act_dim=2)
    algo = make("ibc", TINY, context(ds))
    algo.model = TwoWells(2)
    policy = algo.acting_policy()
    k = TINY["inference_samples"]

    def step(x):
        algo.model.seen.clear()
        policy(TensorDict({"observation": x}, [x.shape[0]]))
        # one row per rollout (the chain repeats it k times; the block pads it to 10 rollouts)
        first = algo.model.seen[0][::k][:2]
        return first.view(-1, 2, 3) * algo.obs_norm.std + algo.obs_norm.mean  # raw [o_t-1, o_t]

    x = [torch.full((2, 3), float(v)) + torch.tensor([[0.0], [100.0]]) for v in range(3)]
    policy.reset(2, seed=0)
    assert torch.allclose(step(x[0]), torch.stack([x[0], x[0]], 1), atol=1e-4)  # first tiled
    assert torch.allclose(step(x[1]), torch.stack([x[0], x[1]], 1), atol=1e-4)
    assert torch.allclose(step(x[2]), torch.stack([x[1], x[2]], 1), atol=1e-4)
    policy.reset(2, seed=0)  # a new episode forgets the old one
    assert torch.allclose(step(x[0]), torch.stack([x[0], x[0]], 1), atol=1e-4)


def test_reset_reseeds_the_sampling():
    algo = make("ibc", TINY, context(EpisodesDataset()))
    obs = np.random.default_rng(0).normal(size=(3, 3))
    a = repeated_actions(algo, obs, 3, seed=4)
    assert np.array_equal(a, repeated_actions(algo, obs, 3, seed=4))
    assert not np.allclose(a, repeated_actions(algo, obs, 3, seed=5))


# ---------------------------------------------------------------------- config, state
@pytest.mark.parametrize("key,value", [
    ("counter_examples", 0), ("langevin_steps", 0), ("inference_samples", -1),
    ("inference_langevin_steps", 0), ("batch_size", 0), ("lr", 0.0), ("width", 0),
    ("depth", 0), ("dropout", 1.0), ("dropout", -0.1), ("obs_history", 0), ("temperature", 0.0),
    ("lr_decay", 0.0), ("activation", "sigmoid"), ("langevin_noise", -1.0),
    ("langevin_step_final", 0.5),
])
def test_bad_settings_name_the_key(key, value):
    with pytest.raises(AlgoConfigError, match=f"algo.{key}"):
        algo_config("ibc", **{key: value})


def test_checkpoint_round_trip_gives_the_same_actions_and_training():
    ds = EpisodesDataset(lengths=(10, 12, 9))
    a = make("ibc", TINY, context(ds))
    a.train_until(2)
    b = make("ibc", TINY, context(ds))
    saved = io.BytesIO()  # through bytes, as a checkpoint file
    torch.save(a.state_dict(), saved)
    saved.seek(0)
    b.load_state_dict(torch.load(saved, weights_only=True))
    assert b.step == 2 and b.lr_sched.last_epoch == 2
    obs = np.random.default_rng(0).normal(size=(3, 3))
    assert np.allclose(repeated_actions(a, obs, 3, seed=5), repeated_actions(b, obs, 3, seed=5),
                       atol=1e-6)
    # the normalisers are state too: a checkpoint acts the same beside other data
    saved.seek(0)
    c = make("ibc", TINY, context(EpisodesDataset(lengths=(3, 4))))
    c.load_state_dict(torch.load(saved, weights_only=True))
    assert np.allclose(repeated_actions(a, obs, 3, seed=5), repeated_actions(c, obs, 3, seed=5),
                       atol=1e-6)
    # minibatch sampler, generator (Langevin negatives), optimiser and LR schedule are state
    for algo in (a, b):
        algo.train_until(4)
    assert all(torch.equal(p, q) for p, q in zip(a.model.parameters(), b.model.parameters()))
    assert a.opt.param_groups[0]["lr"] == b.opt.param_groups[0]["lr"]
    actor = Actor(b)
    actor.reset(3, seed=1)
    assert actor(obs).shape == (3, 2)


class Linear(nn.Module):
    """E(o, a) = w . a: dE/da = w everywhere."""

    def __init__(self, w):
        super().__init__()
        self.w = nn.Parameter(torch.tensor(w))

    def forward(self, obs, action):
        return (action * self.w).sum(-1)


def test_gradient_penalty_is_the_squared_excess_of_the_inf_norm_and_trains_the_weights():
    algo = make("ibc", TINY, context(EpisodesDataset()))
    algo.model = Linear([3.0, -0.5])
    obs = torch.zeros(5, 6)
    terms = algo.loss(obs, torch.zeros(5, 2))
    # |dE/da|_inf = 3 for every action: (3 - margin 1)^2 = 4
    assert float(terms["grad_norm"].detach()) == pytest.approx(3.0)
    assert float(terms["penalty"].detach()) == pytest.approx(4.0)
    (dw,) = torch.autograd.grad(terms["penalty"], algo.model.w)
    assert dw.tolist() == pytest.approx([2 * (3.0 - 1.0), 0.0])  # through the double backward
    algo.model = Linear([0.9, -0.5])  # inside the margin: no penalty
    assert float(algo.loss(obs, torch.zeros(5, 2))["penalty"].detach()) == 0.0
