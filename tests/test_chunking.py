"""Chunked policies: windows, the executed slice, batched calls, EMA, checkpoints, bad horizons."""
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from algorithms.bench import SyntheticDataset
from algorithms.common.base import Context
from algorithms.common.chunking import ChunkExecutor, check_horizons, window_indices

ACT_CFG = dict(epochs=2, batch_size=16, max_batches_per_epoch=2, lr=1e-4, weight_decay=1e-4,
               obs_horizon=4, action_horizon=4, pred_horizon=8, hidden=32, heads=4, ff=64,
               enc_layers=1, dec_layers=1, latent=8, dropout=0.1, activation="relu",
               kl_weight=100.0, temporal_ensemble=False)
DIFF_CFG = dict(epochs=2, batch_size=16, max_batches_per_epoch=2, lr=1e-4, weight_decay=1e-6,
                warmup_steps=2, obs_horizon=4, action_horizon=4, pred_horizon=8,
                down_dims=[16, 32], kernel=5, groups=8, step_dim=16, diffusion_steps=10,
                beta_schedule="squaredcos_cap_v2", inference="ddim", inference_steps=3,
                ema_decay=0.9999)


def _ctx():
    return Context(dataset=SyntheticDataset(n_eps=3, length=20), env_cfg=None, make_train_env=None, seed=0,
                   log=lambda m, s: None)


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
        return np.tile(np.arange(8, dtype=float)[None, :, None], (n, 1, 18)) + 100 * len(calls)

    ex = ChunkExecutor(predict, 4, 4, 8)
    ex.reset(5)
    out = [ex(np.zeros((5, 36)))[:, 0] for _ in range(8)]
    assert len(calls) == 2 and calls[0] == (5, 4, 36)  # one batched call per chunk
    assert [o[0] for o in out] == [103, 104, 105, 106, 203, 204, 205, 206]


def test_temporal_ensemble_averages_overlapping_predictions():
    ex = ChunkExecutor(lambda w: np.ones((w.shape[0], 8, 18)) * w[:, -1, :1].numpy()[:, None],
                       4, 4, 8, temporal_ensemble=True, ensemble_k=0.0)
    ex.reset(1)
    a0 = ex(np.full((1, 36), 1.0))
    a1 = ex(np.full((1, 36), 3.0))
    assert np.allclose(a0, 1.0) and np.allclose(a1, 2.0)  # mean of the two predictions for t=1


@pytest.mark.parametrize("h,a,p", [(0, 4, 8), (4, 6, 8), (4, 0, 8)])
def test_impossible_horizons(h, a, p):
    with pytest.raises(ValueError, match="horizon"):
        check_horizons(h, a, p)


def test_act_hidden_not_divisible_by_heads():
    from algorithms.act import ACT
    with pytest.raises(ValueError, match="divisible"):
        ACT(OmegaConf.create(dict(ACT_CFG, hidden=30)), _ctx())


def test_unet_downsampling_must_divide_horizon():
    from algorithms.diffusion import DiffusionPolicy
    with pytest.raises(ValueError, match="down-sampling"):
        DiffusionPolicy(OmegaConf.create(dict(DIFF_CFG, down_dims=[8, 16, 32, 64, 128])), _ctx())


def test_ema_is_separate_from_training_weights():
    from algorithms.diffusion import DiffusionPolicy
    algo = DiffusionPolicy(OmegaConf.create(DIFF_CFG), _ctx())
    algo.train_until(2)
    algo.reset_policy(1)
    train_w = [p.detach().clone() for p in algo.model.parameters()]
    ema_w = [p.detach().clone() for p in algo.ema_model.parameters()]
    assert any(not torch.allclose(a, b) for a, b in zip(train_w, ema_w))
    algo.act(np.zeros((1, 36)))
    assert all(torch.equal(a, p) for a, p in zip(train_w, algo.model.parameters()))


@pytest.mark.parametrize("name,cfg", [("act", ACT_CFG), ("diffusion", DIFF_CFG)])
def test_checkpoint_reloads_to_the_same_actions(name, cfg):
    from algorithms.common.base import build
    a = build(name, OmegaConf.create(cfg), _ctx())
    a.train_until(1)
    b = build(name, OmegaConf.create(cfg), _ctx())
    b.load_state_dict(a.state_dict())
    obs = np.random.default_rng(0).normal(size=(3, 36))
    out = []
    for algo in (a, b):
        algo.reset_policy(3, seed=5)
        out.append(np.stack([algo.act(obs) for _ in range(5)]))
    assert np.allclose(out[0], out[1], atol=1e-6)
