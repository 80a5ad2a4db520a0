"""Chunked policies: windows, the executed slice, batched calls, EMA, checkpoints, bad horizons."""
import io

import numpy as np
import pytest
import torch
from helpers import Actor, context, make, repeated_actions

from algorithms.bench import SyntheticDataset
from algorithms.common.chunking import ChunkExecutor, window_indices
from algorithms.config import AlgoConfigError, algo_config
from algorithms.config.chunked import check_horizons

ACT_CFG = dict(epochs=2, batch_size=16, max_batches_per_epoch=2, lr=1e-4, weight_decay=1e-4,
               obs_horizon=4, action_horizon=4, pred_horizon=8, hidden=32, heads=4, ff=64,
               enc_layers=1, dec_layers=1, latent=8, dropout=0.1, activation="relu",
               kl_weight=100.0, temporal_ensemble=False)
DIFF_CFG = dict(epochs=2, batch_size=16, max_batches_per_epoch=2, lr=1e-4, weight_decay=1e-6,
                warmup_steps=2, obs_horizon=4, action_horizon=4, pred_horizon=8,
                down_dims=[16, 32], kernel=5, groups=8, step_dim=16, diffusion_steps=10,
                beta_schedule="squaredcos_cap_v2", inference="ddim", inference_steps=3, ddim_eta=0.0,
                ema_decay=0.9999)


def _ctx():
    return context(SyntheticDataset(n_eps=3, length=20))


def test_windows_are_edge_padded_within_episodes():
    ep = torch.tensor([0, 0, 0, 0, 0, 1, 1, 1])
    obs_idx, act_idx = window_indices(ep, 4, 8)
    assert obs_idx[0].tolist() == [0, 0, 0, 0] and obs_idx[4].tolist() == [1, 2, 3, 4]
    assert obs_idx[5].tolist() == [5, 5, 5, 5]  # the next episode never sees the previous one
    assert act_idx[0].tolist() == [0, 0, 0, 0, 1, 2, 3, 4]
    assert act_idx[4].tolist() == [1, 2, 3, 4, 4, 4, 4, 4]  # last action repeated
    assert act_idx[7].tolist() == [5, 5, 6, 7, 7, 7, 7, 7]
    # row obs_horizon-1 of the target chunk is the action taken at t itself
    assert (act_idx[:, 3] == torch.arange(8)).all()


def test_executor_runs_rows_3_to_6_with_one_call_per_chunk():
    calls = []

    def predict(window):
        calls.append(window.shape)
        n = window.shape[0]
        return torch.arange(8.0)[None, :, None].repeat(n, 1, 18) + 100 * len(calls)

    ex = ChunkExecutor(predict, 4, 4, 8)
    ex.reset(5)
    out = [ex(torch.zeros(5, 36))[:, 0] for _ in range(8)]
    assert len(calls) == 2 and calls[0] == (5, 4, 36)  # one batched call per chunk
    assert [o[0] for o in out] == [103, 104, 105, 106, 203, 204, 205, 206]


def test_temporal_ensemble_averages_overlapping_predictions():
    ex = ChunkExecutor(lambda w: torch.ones(w.shape[0], 8, 18) * w[:, -1, :1][:, None],
                       4, 4, 8, temporal_ensemble=True, ensemble_k=0.0)
    ex.reset(1)
    a0 = ex(torch.full((1, 36), 1.0))
    a1 = ex(torch.full((1, 36), 3.0))
    assert torch.allclose(a0, torch.tensor(1.0)) and torch.allclose(a1, torch.tensor(2.0))  # mean of the two predictions for t=1


@pytest.mark.parametrize("h,a,p", [(0, 4, 8), (4, 6, 8), (4, 0, 8)])
def test_impossible_horizons(h, a, p):
    with pytest.raises(ValueError, match="horizon"):
        check_horizons(h, a, p)


@pytest.mark.parametrize("name,cfg,msg", [
    ("act", dict(ACT_CFG, hidden=30), "divisible"),
    ("diffusion", dict(DIFF_CFG, down_dims=[8, 16, 32, 64, 128]), "down-sampling"),
    ("act", dict(ACT_CFG, action_horizon=6), "does not fit"),
    ("diffusion", dict(DIFF_CFG, inference="euler"), "valid: ddpm, ddim"),
])
def test_impossible_settings_fail_before_building(name, cfg, msg):
    with pytest.raises(AlgoConfigError, match=msg):
        algo_config(name, "paper", **cfg)


@pytest.mark.slow
def test_ema_is_separate_from_training_weights():
    algo = make("diffusion", DIFF_CFG, _ctx())
    algo.train_until(2)
    actor = Actor(algo)
    actor.reset(1)
    train_w = [p.detach().clone() for p in algo.model.parameters()]
    ema_w = [p.detach().clone() for p in algo.ema_model.parameters()]
    assert any(not torch.allclose(a, b) for a, b in zip(train_w, ema_w))
    actor(np.zeros((1, 36)))
    assert all(torch.equal(a, p) for a, p in zip(train_w, algo.model.parameters()))


@pytest.mark.parametrize("name,cfg", [("act", ACT_CFG),
                                      pytest.param("diffusion", DIFF_CFG, marks=pytest.mark.slow)])
def test_checkpoint_reloads_to_the_same_actions_and_training(name, cfg):
    a = make(name, cfg, _ctx())
    a.train_until(1)
    b = make(name, cfg, _ctx())
    saved = io.BytesIO()  # through bytes, as a checkpoint file (no shared tensors)
    torch.save(a.state_dict(), saved)
    saved.seek(0)
    b.load_state_dict(torch.load(saved, weights_only=True))
    obs = np.random.default_rng(0).normal(size=(3, 36))
    assert np.allclose(repeated_actions(a, obs, 5, seed=5), repeated_actions(b, obs, 5, seed=5),
                       atol=1e-6)
    # the replay buffer's sampler and generator are part of the state: training goes on alike
    # (dropout draws from torch's global generator, which train.py checkpoints itself)
    for algo in (a, b):
        torch.manual_seed(0)
        algo.train_until(2)
    assert all(torch.equal(p, q) for p, q in zip(a.model.parameters(), b.model.parameters()))
