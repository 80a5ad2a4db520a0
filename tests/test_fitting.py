"""Each algorithm really learns: it fits a tiny deterministic dataset well (tests that fail
when the learning code is broken), plus ACT's temporal-ensembling weight order and the
Diffusion policy acting with its EMA weights.

The dataset: 4 episodes of 40 steps of a smooth latent trajectory s(t) = [sin(wt + phi_e),
cos(wt + phi_e), t / T, c_e] mapped linearly to the 36-D observation; the action is
tanh(B s(t)), a smooth deterministic function of the observation (and the window of past
observations determines the future actions, so the chunks are learnable too).
"""
import numpy as np
import pytest
import torch
from helpers import Actor, context, make
from tensordict import TensorDict

from algorithms.common.chunking import ChunkExecutor

N_EPS, LENGTH = 4, 40


class SmoothDataset:
    def __init__(self, n_eps=N_EPS, length=LENGTH):
        g = torch.Generator().manual_seed(0)
        t = torch.arange(length, dtype=torch.float32)
        lat = []
        for e in range(n_eps):
            phi = 0.7 * e
            lat.append(torch.stack([torch.sin(0.08 * t + phi), torch.cos(0.08 * t + phi),
                                    t / length, torch.full_like(t, (e - 1.5) / 1.5)], 1))
        s = torch.cat(lat)  # (N, 4)
        obs = s @ torch.randn(4, 36, generator=g) + 0.1 * torch.randn(36, generator=g)
        act = torch.tanh(s @ torch.randn(4, 18, generator=g) * 0.8)
        n = n_eps * length
        self.data = TensorDict({"observation": obs, "action": act,
                                "episode": torch.arange(n_eps).repeat_interleave(length)}, [n])


def _ctx(log=None):
    return context(SmoothDataset(), log)


@pytest.fixture(autouse=True)
def _one_thread(one_thread):
    """Training tests run on one thread from a fixed global seed (see conftest)."""


BC_CFG = dict(iterations=1500, batch_size=64, lr=1e-3, hidden=[64, 64], activation="tanh",
              obsnorm="expertdata", l1=0.0, l2=0.0, deterministic_eval=True, log_every=100)
ACT_CFG = dict(epochs=60, batch_size=32, max_batches_per_epoch=None, lr=1e-3, weight_decay=1e-4,
               obs_horizon=4, action_horizon=4, pred_horizon=8, hidden=32, heads=4, ff=64,
               enc_layers=1, dec_layers=1, latent=8, dropout=0.0, activation="relu",
               kl_weight=10.0, temporal_ensemble=False)
DIFF_CFG = dict(epochs=2, batch_size=32, max_batches_per_epoch=None, lr=1e-4, weight_decay=1e-6,
                warmup_steps=2, obs_horizon=4, action_horizon=4, pred_horizon=8,
                down_dims=[16, 32], kernel=5, groups=8, step_dim=16, diffusion_steps=10,
                beta_schedule="squaredcos_cap_v2", inference="ddim", inference_steps=3, ddim_eta=0.0,
                ema_decay=0.9)


def test_bc_fits_the_training_actions():
    from algorithms.bc import BC
    ds = SmoothDataset()
    obs, act = ds.data["observation"].numpy(), ds.data["action"].numpy()
    algo = make("bc", BC_CFG, _ctx())
    assert isinstance(algo, BC)
    actor = Actor(algo)
    actor.reset(len(obs), seed=0)
    untrained = np.abs(actor(obs) - act).mean()  # zero-initialised mean layer: predicts 0
    algo.train_until(algo.total_steps)
    assert algo.step == BC_CFG["iterations"]
    actor.reset(len(obs), seed=0)
    mae = np.abs(actor(obs) - act).mean()
    mean_baseline = np.abs(act.mean(0) - act).mean()  # what a wrong-target fit converges to
    print(f"BC MAE {mae:.4f} untrained {untrained:.4f} mean-baseline {mean_baseline:.4f}")
    # measured: MAE 0.0036 (threshold 0.03); untrained 0.53 and the mean-action fit a wrong
    # target or no update converges to: 0.42
    assert mae < 0.03
    assert mae < 0.1 * mean_baseline and mae < 0.1 * untrained


def _chunks(algo):
    """Predicted (z = 0) and target chunks, raw units, for every training window."""
    w = algo.windows(TensorDict({"window": torch.arange(len(algo.windows))}, [len(algo.windows)]))
    return algo._predict_raw(w["obs_window"]).numpy(), w["action_chunk"].numpy()


@pytest.mark.slow
def test_act_fits_the_training_chunks():
    from algorithms.act import ACT
    losses = []
    algo = make("act", ACT_CFG, _ctx(lambda m, s: losses.append(m["train/loss"])))
    assert isinstance(algo, ACT)
    pred0, target = _chunks(algo)
    untrained = np.abs(pred0 - target).mean()
    algo.train_until(algo.total_steps)
    assert algo.step == ACT_CFG["epochs"] and len(losses) == ACT_CFG["epochs"]
    pred, target = _chunks(algo)
    assert pred.shape == target.shape == (N_EPS * LENGTH, 8, 18)
    mae = np.abs(pred - target).mean()
    mean_baseline = np.abs(target.reshape(-1, 18).mean(0) - target).mean()
    print(f"ACT MAE {mae:.4f} untrained {untrained:.4f} mean-baseline {mean_baseline:.4f} "
          f"loss {losses[0]:.3f} -> {losses[-1]:.3f}")
    # measured: MAE 0.025 (threshold 0.06); untrained 0.78, mean-chunk baseline 0.42
    assert mae < 0.06
    assert mae < 0.2 * mean_baseline and mae < 0.2 * untrained
    # closed loop through the executor (one chunk per 4 steps, rows 3..6 executed), the four
    # episodes side by side: the executed actions are the training actions of steps 0..7
    actor = Actor(algo)
    actor.reset(N_EPS)
    starts = np.arange(N_EPS) * LENGTH
    data = SmoothDataset().data
    executed = np.stack([actor(data["observation"][starts + t]) for t in range(8)])
    expert = np.stack([data["action"][starts + t].numpy() for t in range(8)])
    assert algo.executor.calls == 2
    closed_loop = np.abs(executed - expert).mean()
    print(f"ACT closed-loop MAE {closed_loop:.4f}")  # measured 0.033 (threshold 0.06)
    assert closed_loop < 0.06


@pytest.mark.slow
def test_diffusion_loss_falls():
    from algorithms.diffusion import Diffusion
    losses = []
    # The U-Net's finest skip is unused (as in the original), so everything passes through
    # down_dims[0] x P/2 numbers: it must be >= P x 18 for the noise to be predictable at all
    # (down_dims [16, 32] plateaus at ~0.98); 64 x 4 = 256 >= 144.
    cfg = dict(DIFF_CFG, epochs=60, lr=1e-3, weight_decay=0.0, warmup_steps=50,
               down_dims=[64, 128], step_dim=32)
    algo = make("diffusion", cfg, _ctx(lambda m, s: losses.append(m["train/loss"])))
    assert isinstance(algo, Diffusion)
    algo.train_until(algo.total_steps)
    assert len(losses) == cfg["epochs"]
    first, last = losses[0], float(np.mean(losses[-3:]))
    print(f"diffusion loss {first:.4f} -> {last:.4f} ({first / last:.2f}x)")
    # measured: 1.105 -> 0.486 (2.27x); an optimiser that never steps, or a target other
    # than the added noise, stays at >= ~1 (predicting zero noise gives exactly 1)
    assert last < first / 1.7
    assert last < 0.65


def test_temporal_ensemble_weights_favour_the_oldest_prediction():
    """ACT's convention: w_i = exp(-k i) with i = 0 the OLDEST prediction for this step."""
    h, a, p, k = 4, 4, 8, 0.5
    calls = []

    def predict(window):
        c = len(calls)
        calls.append(c)
        # chunk of call c: row r holds 100 (c + 1) + r, on every action dimension
        rows = 100.0 * (c + 1) + torch.arange(p, dtype=torch.float64)
        return rows[None, :, None].repeat(window.shape[0], 1, 18)

    ex = ChunkExecutor(predict, h, a, p, temporal_ensemble=True, ensemble_k=k)
    ex.reset(2)
    for t in range(9):
        out = ex(torch.zeros(2, 36)).numpy()
        # predictions for step t: from the calls made at steps s = t-4 .. t (the executed part
        # of a chunk, rows h-1 .. p-1, covers p - h + 1 = 5 steps), row h-1 + (t - s)
        made = [s for s in range(t + 1) if t - s < p - h + 1]  # oldest first
        vals = [100.0 * (s + 1) + (h - 1) + (t - s) for s in made]
        w = [np.exp(-k * i) for i in range(len(vals))]
        expected = sum(wi * v for wi, v in zip(w, vals)) / sum(w)
        assert np.allclose(out, expected), (t, out[0, 0], expected)
        if len(vals) > 1:  # the opposite order (newest weighted most) would give another value
            rev = sum(wi * v for wi, v in zip(w, vals[::-1])) / sum(w)
            assert abs(rev - expected) > 1.0
    assert len(calls) == 9  # one network call per step when ensembling


def _tiny_diffusion(steps=2):
    from algorithms.diffusion import Diffusion
    torch.manual_seed(0)  # the U-Net's initial weights come from the global generator
    cfg = dict(DIFF_CFG, epochs=steps, max_batches_per_epoch=1, ema_decay=0.9999)
    algo = make("diffusion", cfg, _ctx())
    assert isinstance(algo, Diffusion)
    algo.train_until(steps)
    algo.actor = Actor(algo)
    return algo


def _rollout(algo, obs, seed=3, steps=5):
    algo.actor.reset(len(obs), seed=seed)
    return np.stack([algo.actor(obs) for _ in range(steps)])


def test_diffusion_acts_with_the_ema_weights():
    obs = SmoothDataset().data["observation"][:3].numpy()
    ref = _rollout(_tiny_diffusion(), obs)

    # Same run, then the training weights wrecked before the evaluation starts: the policy reset
    # copies the EMA (kept apart from the training net) into the evaluation net, so nothing
    # of the training weights may reach the actions.
    algo = _tiny_diffusion()
    assert any(not torch.equal(e, m) for e, m in
               zip(algo.ema.shadow_params, algo.model.parameters()))
    with torch.no_grad():
        for prm in algo.model.parameters():
            prm.add_(torch.randn_like(prm) * 10.0)
    wrecked = [prm.detach().clone() for prm in algo.model.parameters()]
    out = _rollout(algo, obs)
    # evaluating leaves the training weights alone (the authors' reference code
    # copied the EMA over them)
    assert all(torch.equal(w, prm) for w, prm in zip(wrecked, algo.model.parameters()))
    assert np.allclose(out, ref, atol=1e-6)
    # the policy reset synced the evaluation net to the EMA's shadow weights
    assert all(torch.equal(e, s) for e, s in
               zip(algo.ema_model.parameters(), algo.ema.shadow_params))
    with torch.no_grad():  # also when the training weights change during the evaluation
        for prm in algo.model.parameters():
            prm.zero_()
    algo.actor.reset(len(obs), seed=3)
    first = algo.actor(obs)
    assert np.allclose(first, ref[0], atol=1e-6)

    # and the evaluation net is what acts: perturbing it (after the reset's sync) matters
    algo.actor.reset(len(obs), seed=3)
    with torch.no_grad():
        for prm in algo.ema_model.parameters():
            prm.add_(torch.randn_like(prm) * 0.5)
    assert not np.allclose(algo.actor(obs), ref[0], atol=1e-3)
