"""Devices: networks on `device`, simulation on CPU, checkpoints that load anywhere.

Tests marked `cuda` need a CUDA device and are skipped without one (CI runs on CPU)."""
import io

import numpy as np
import pytest
import torch
from helpers import context, make, repeated_actions

from algorithms.bench import SyntheticDataset

BC = dict(iterations=20, batch_size=16, lr=1e-3, hidden=[32], activation="tanh",
          obsnorm="expertdata", l1=0.0, l2=0.0, deterministic_eval=True, log_every=10)
ACT = dict(epochs=1, batch_size=16, max_batches_per_epoch=2, lr=1e-4, weight_decay=1e-4,
           obs_horizon=4, action_horizon=4, pred_horizon=8, hidden=32, heads=4, ff=64,
           enc_layers=1, dec_layers=1, latent=8, dropout=0.0, activation="relu", kl_weight=10.0)
needs_cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")


def _through_bytes(state):
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return torch.load(buf, map_location="cpu", weights_only=True)


def test_cuda_is_refused_clearly_without_a_gpu():
    from algorithms.common.numerics import resolve_device
    from algorithms.common.run_settings import ConfigError

    assert resolve_device("cpu") == torch.device("cpu")
    if torch.cuda.is_available():
        assert resolve_device("auto").type == "cuda"
    else:
        assert resolve_device("auto") == torch.device("cpu")
        with pytest.raises(ConfigError, match="no CUDA device; use device=cpu"):
            resolve_device("cuda")


@pytest.mark.cuda
@needs_cuda
@pytest.mark.parametrize("name,cfg", [("bc", BC), ("act", ACT)])
def test_trained_on_gpu_acts_the_same_on_cpu(name, cfg):
    ds = SyntheticDataset(n_eps=3, length=20)
    gpu = make(name, cfg, context(ds, device=torch.device("cuda")))
    gpu.train_until(gpu.total_steps)
    assert next(gpu.model.parameters() if name == "act" else gpu.net.parameters()).is_cuda
    cpu = make(name, cfg, context(ds))
    cpu.load_state_dict(_through_bytes(gpu.state_dict()))
    obs = np.random.default_rng(0).normal(size=(4, 36))
    assert np.allclose(repeated_actions(gpu, obs, 4, seed=1), repeated_actions(cpu, obs, 4, seed=1),
                       atol=1e-4)


# ------------------------------------------------------- what a CPU can check of the GPU paths
def test_make_env_refuses_a_cuda_env():
    from bimanual import make_env

    with pytest.raises(ValueError, match="the simulation runs on the CPU"):
        make_env("zero_noise", num_envs=2, horizon=5, device="cuda")


def test_checkpoint_carries_the_cuda_rng_slot():
    from algorithms.common import checkpoint

    state = _through_bytes(checkpoint.rng_state())
    assert "cuda" in state
    assert state["cuda"] is None if not torch.cuda.is_available() else len(state["cuda"]) >= 1
    torch.manual_seed(3)
    want = torch.rand(3)
    torch.manual_seed(3)
    saved = checkpoint.rng_state()
    del saved["cuda"]  # a checkpoint from before the slot existed still restores
    torch.rand(5)
    checkpoint.set_rng_state(saved)
    assert torch.equal(torch.rand(3), want)


def test_numerics_are_configured_and_recorded():
    from algorithms.common import numerics

    rec = numerics.configure(torch.device("cpu"), "tf32")
    assert rec["tf32"] and torch.backends.cuda.matmul.allow_tf32 and torch.backends.cudnn.allow_tf32
    rec = numerics.configure(torch.device("cpu"), "32")
    assert rec == {"precision": "32", "tf32": False, "deterministic_algorithms": True,
                   "cublas_workspace_config": ":4096:8"}
    assert not torch.backends.cuda.matmul.allow_tf32 and torch.backends.cudnn.deterministic
    assert torch.are_deterministic_algorithms_enabled()
    with pytest.raises(ValueError, match="valid: 32, tf32, bf16"):
        numerics.configure(torch.device("cpu"), "16")
    cpu = numerics.device_record(torch.device("cpu"))
    assert cpu["type"] == "cpu" and cpu["cuda"] is None
    gpu = {"type": "cuda", "name": "NVIDIA H100 80GB HBM3", "cuda": "12.8", "cudnn": 91000}
    assert numerics.device_difference(gpu, gpu) == [] and numerics.device_difference(None, cpu) == []
    (why,) = numerics.device_difference(gpu, cpu)
    assert why.startswith("it was evaluated on cuda (NVIDIA H100 80GB HBM3") and "this on cpu" in why


@pytest.mark.slow
def test_gpu_check_says_there_is_no_gpu_and_its_checks_pass_on_the_cpu(tmp_path):
    import json

    from algorithms import gpu_check

    if not torch.cuda.is_available():
        assert gpu_check.main(["--out", str(tmp_path / "none.json")]) is None
        assert not (tmp_path / "none.json").exists()
    out = tmp_path / "cpu.json"
    gpu_check.main(["--device", "cpu", "--tiny", "--no-throughput", "--steps", "4",
                    "--only", "bc,gail,act,ibc", "--out", str(out)])
    rep = json.loads(out.read_text())
    assert rep["passed"] == {"bc": True, "gail": True, "act": True, "ibc": True}, rep["results"]
    assert all(r["repeat_max_diff"] == 0.0 for r in rep["results"].values())
    assert rep["device"]["type"] == "cpu" and rep["numerics"]["deterministic_algorithms"]


@pytest.mark.cuda
@needs_cuda
@pytest.mark.parametrize("name", ["bc", "dagger", "gail", "act", "diffusion", "ibc"])
def test_each_algorithm_on_cuda_trains_resumes_and_acts_on_either_device(name):
    """gpu_check's checks at tiny sizes: fp32 and bf16 losses finite; a checkpoint round trip
    (CUDA RNG included: ACT's dropout masks) equals the uninterrupted run; the CUDA-trained
    weights act on the CPU, and CPU weights on CUDA, within 1e-4 with the same per-rollout
    streams (BC samples, Diffusion's noise, IBC's chains)."""
    from algorithms import gpu_check

    rec = gpu_check.check_one(name, torch.device("cuda"), 4, tiny=True)
    assert rec["losses_finite_32"] and rec["losses_finite_bf16"], rec
    assert rec["resume_max_diff"] == 0.0, rec
    assert rec["device_to_cpu_action_diff"] <= 1e-4 and rec["cpu_to_device_action_diff"] <= 1e-4, rec
