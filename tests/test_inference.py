"""The optimised acting paths reproduce the straightforward ones (same seed, <= 1e-5):
Diffusion's channels-last U-Net with batched FiLM and precomputed scheduler constants, IBC's
hand-written energy gradient with hoisted observation projection, the inference-mode
chunked policy, and the frozen weights during Langevin chains."""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from algorithms.bench import SyntheticDataset
from algorithms.common.base import Context, build
from algorithms.config import algo_config
from algorithms.diffusion import ConditionalUNet1D
from bimanual.seeding import RolloutStreams, row_seeds


def _data():
    return SyntheticDataset(n_eps=3, length=20, obs_dim=6, act_dim=4)


def _algo(name, **cfg):
    d = _data()
    ctx = Context(dataset=d, obs_dim=6, act_dim=4, seed=0)
    return build(algo_config(name, "paper", **cfg), ctx)


def _perturb(module, std=0.2):
    g = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for p in module.parameters():  # non-trivial norms, biases and FiLM
            p.add_(std * torch.randn(p.shape, generator=g))


@pytest.mark.parametrize("batch", [1, 3])
def test_unet_channels_last_matches_forward(batch):
    torch.manual_seed(0)
    net = ConditionalUNet1D(4, 12, [8, 16, 32], 5, 4, 8, 8).eval().requires_grad_(False)
    _perturb(net)
    x, obs = torch.randn(batch, 8, 4), torch.randn(batch, 12)
    ts = torch.tensor([9, 3, 0])
    films = net.films(ts, obs)
    for i, t in enumerate(ts):
        ref = net(x, t.expand(batch), obs)
        out = net.forward_cl(x, [f[i] for f in films])
        assert torch.allclose(out, ref, atol=1e-5, rtol=0), (out - ref).abs().max()


@pytest.mark.parametrize("inference,steps,eta", [("ddpm", 10, 0.0), ("ddim", 5, 0.0), ("ddim", 5, 1.0),
                                                ("ddim", 3, 0.5)])
@pytest.mark.parametrize("batch", [1, 3])
def test_diffusion_predict_matches_reference(inference, steps, eta, batch):
    algo = _algo("diffusion", down_dims=[8, 16, 32], groups=4, step_dim=8, diffusion_steps=10,
                 inference=inference, inference_steps=steps, ddim_eta=eta)
    _perturb(algo.ema_model)
    algo.film_rows = 4  # several FiLM products per call
    obs = algo.obs_norm(torch.randn(batch, 4, 6))
    with torch.inference_mode():
        algo.streams = RolloutStreams(row_seeds(5, batch))
        ref = algo.predict_reference(obs)
        states = [g.get_state() for g in algo.streams.gens]
        algo.streams = RolloutStreams(row_seeds(5, batch))
        out = algo.predict(obs)
        # each rollout's stream gave the same noise draws, as many of them
        assert all(torch.equal(g.get_state(), st) for g, st in zip(algo.streams.gens, states))
    assert torch.allclose(out, ref, atol=1e-5, rtol=0), (out - ref).abs().max()


def test_diffusion_policy_output_is_ordinary_tensor():
    algo = _algo("diffusion", down_dims=[8, 16], groups=4, step_dim=8, diffusion_steps=4,
                 inference="ddim", inference_steps=2, obs_horizon=2, action_horizon=2,
                 pred_horizon=4)
    policy = algo.acting_policy()
    policy.reset(2, 0)
    act = policy(TensorDict({"observation": torch.randn(2, 6)}, [2]))["action"]
    assert not act.is_inference()
    act.add_(1.0)  # callers may write into it


@pytest.mark.parametrize("depth", [4, 3])
@pytest.mark.parametrize("batch", [1, 3])
def test_ibc_fast_chain_matches_autograd(depth, batch):
    algo = _algo("ibc", depth=depth, width=32, inference_samples=16, inference_langevin_steps=10)
    algo.chain_rows = 20  # several row blocks per step
    obs = torch.randn(batch, 2, 6)
    algo.streams = RolloutStreams(row_seeds(3, batch))
    ref = algo.act_norm(algo.predict_reference(obs))
    algo.streams = RolloutStreams(row_seeds(3, batch))
    out = algo.act_norm(algo.predict(obs))
    assert torch.allclose(out, ref, atol=1e-5, rtol=0), (out - ref).abs().max()
    assert all(p.requires_grad for p in algo.model.parameters())  # restored after sampling


def test_ibc_energy_grad_matches_autograd():
    from algorithms.ibc import EnergyGrad

    algo = _algo("ibc", depth=4, width=32)
    _perturb(algo.model, 0.1)
    algo.model.eval()
    obs = torch.randn(3, 12)
    a = torch.rand(3 * 5, 4) * 2 - 1
    eg = EnergyGrad(algo.model, obs, 5)
    a_ref = a.clone().requires_grad_(True)
    e_ref = algo.model(obs.repeat_interleave(5, 0), a_ref)
    (g_ref,) = torch.autograd.grad(e_ref.sum(), a_ref)
    with torch.inference_mode():
        assert torch.allclose(eg.energy(a), e_ref.detach(), atol=1e-5)
        assert torch.allclose(eg.grad(a), g_ref, atol=1e-5)


def test_ibc_training_chain_no_weight_grads():
    algo = _algo("ibc", depth=2, width=16, batch_size=4, counter_examples=3, langevin_steps=3)
    obs = torch.randn(4, 12)
    neg = algo.training_chain(obs, 3, 3)
    assert neg.shape == (4, 3, 4) and not neg.requires_grad
    assert all(p.grad is None and p.requires_grad for p in algo.model.parameters())
    algo.train_until(2)  # the update still gets its weight gradients
    assert all(p.grad is not None for p in algo.model.parameters())
