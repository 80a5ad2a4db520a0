"""`make bench-peer` (in the interop venv): training samples/s of the project's ACT and
Diffusion Policy against LeRobot's at matched sizes, on the same data, one thread each, the
two taking turns `--repeats` times in one process so that a change of the machine's load falls
on both.

The data: the first `--demos` episodes of the zero-noise expert dataset, and its LeRobot export
(written here) for LeRobot. Each side runs its own training step as its trainer runs it: the
project's `train_until` (windows gathered from tensors in memory), LeRobot's DataLoader over
`LeRobotDataset` (num_workers 0: one thread) with its pre-processor, `forward`, backward,
gradient clipping at its preset and the optimizer step (what `lerobot-train`'s update does,
without accelerate). Matched: widths, layers, heads, latent, KL weight, chunk and executed
steps, batch, optimizer and learning rate (ACT); the U-Net's widths, kernel, groups,
step-embedding size, observation window, horizon, batch, train timesteps (Diffusion). Not
matched (each model's own design): ACT's observation window (the project's sees 4 frames as
one token, LeRobot's 1: its `n_obs_steps` must be 1), the chunk's alignment, LeRobot's
gradient clipping; the parameter counts are in the report.

Writes outputs/bench/peer.json.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import bimanual  # noqa: F401  (first: pins the CPU numerics)
import torch

from bimanual.machine import machine, write_report

os.environ.setdefault("HF_HUB_OFFLINE", "1")
TARGET = 1.5  # the project's samples/s at least this many times LeRobot's, for both


def ours(name: str, dataset, batches: int):
    """(step function of `batches` batches, samples per call, parameter count)."""
    from algorithms.common.base import Context, build
    from algorithms.config import algo_config

    cfg = algo_config(name, "cpu", max_batches_per_epoch=batches)
    data = dataset.data
    ctx = Context(dataset=dataset, obs_dim=data["observation"].shape[1],
                  act_dim=data["action"].shape[1], seed=0, device=torch.device("cpu"))
    algo = build(cfg, ctx)
    model = algo.model
    return (lambda: algo.train_until(algo.step + 1)), batches * cfg.batch_size, \
        sum(p.numel() for p in model.parameters()), cfg


def lerobot_config(name: str, ours_cfg, features: dict):
    from lerobot.configs import FeatureType, NormalizationMode

    outputs = {k: f for k, f in features.items() if f.type is FeatureType.ACTION}
    inputs = {k: f for k, f in features.items() if k not in outputs}
    minmax = {"STATE": NormalizationMode.MIN_MAX, "ENV": NormalizationMode.MIN_MAX,
              "ACTION": NormalizationMode.MIN_MAX}
    if name == "act":
        from lerobot.policies.act.configuration_act import ACTConfig

        return ACTConfig(input_features=inputs, output_features=outputs, device="cpu",
                         normalization_mapping=minmax, dim_model=ours_cfg.hidden,
                         n_heads=ours_cfg.heads, dim_feedforward=ours_cfg.ff,
                         n_encoder_layers=ours_cfg.enc_layers, n_vae_encoder_layers=ours_cfg.enc_layers,
                         n_decoder_layers=ours_cfg.dec_layers, latent_dim=ours_cfg.latent,
                         kl_weight=ours_cfg.kl_weight, dropout=ours_cfg.dropout,
                         chunk_size=ours_cfg.pred_horizon, n_action_steps=ours_cfg.action_horizon,
                         optimizer_lr=ours_cfg.lr, optimizer_weight_decay=ours_cfg.weight_decay,
                         pretrained_backbone_weights=None)
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

    return DiffusionConfig(input_features=inputs, output_features=outputs, device="cpu",
                           normalization_mapping=minmax, n_obs_steps=ours_cfg.obs_horizon,
                           horizon=ours_cfg.pred_horizon, n_action_steps=ours_cfg.action_horizon,
                           drop_n_last_frames=0, down_dims=tuple(ours_cfg.down_dims),
                           kernel_size=ours_cfg.kernel, n_groups=ours_cfg.groups,
                           diffusion_step_embed_dim=ours_cfg.step_dim,
                           num_train_timesteps=ours_cfg.diffusion_steps,
                           beta_schedule=ours_cfg.beta_schedule, optimizer_lr=ours_cfg.lr,
                           optimizer_weight_decay=ours_cfg.weight_decay,
                           pretrained_backbone_weights=None)


def theirs(name: str, ours_cfg, export: Path, batches: int):
    """LeRobot's policy at `ours_cfg`'s sizes: (step function, samples per call, parameters)."""
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.utils.feature_utils import dataset_to_policy_features
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    meta = LeRobotDatasetMetadata("local/bimanual", root=export)
    features = {k: v for k, v in dataset_to_policy_features(meta.features).items()
                if k in ("observation.state", "observation.environment_state", "action")}
    config = lerobot_config(name, ours_cfg, features)
    ds = LeRobotDataset("local/bimanual", root=export,
                        delta_timestamps=resolve_delta_timestamps(config, meta))
    policy = get_policy_class(name)(config)  # a fresh policy of that config
    pre, _ = make_pre_post_processors(config, dataset_stats=meta.stats)
    opt = config.get_optimizer_preset().build(policy.get_optim_params())
    clip = config.get_optimizer_preset().grad_clip_norm
    loader = torch.utils.data.DataLoader(ds, batch_size=ours_cfg.batch_size, shuffle=True,
                                         num_workers=0, drop_last=True)
    it = iter(loader)

    def step():
        nonlocal it
        policy.train()
        t0 = time.perf_counter()
        for _ in range(batches):
            t = time.perf_counter()
            try:
                batch = next(it)
            except StopIteration:
                it = iter(loader)
                batch = next(it)
            batch = pre(batch)
            step.loading_s += time.perf_counter() - t
            loss, _ = policy.forward(batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), clip)
            opt.step()
        step.total_s += time.perf_counter() - t0
    step.loading_s = step.total_s = 0.0
    return step, batches * ours_cfg.batch_size, sum(p.numel() for p in policy.parameters())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="outputs/bench/peer.json")
    p.add_argument("--root", default="data/datasets", help="where the zero-noise dataset is")
    p.add_argument("--demos", type=int, default=50)
    p.add_argument("--batches", type=int, default=20, help="training batches per timed call")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--only", default="act,diffusion")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    from bimanual.config import load_env_config
    from bimanual.dataset import dataset_dir, load_dataset
    from bimanual.lerobot import write_lerobot

    cfg = load_env_config("zero_noise")
    folder = dataset_dir(Path(args.root), "zero_noise", "train", cfg.scene.variant)
    dataset = load_dataset(folder, n_episodes=args.demos)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        export = Path(tmp) / "export"
        write_lerobot(dataset, export)
        for name in args.only.split(","):
            mine, n_mine, params_mine, ocfg = ours(name, dataset, args.batches)
            other, n_other, params_other = theirs(name, ocfg, export, args.batches)
            mine(), other()  # warm-up: first-call allocations, the loader's first pass
            other.loading_s = other.total_s = 0.0
            rates = {"ours": [], "lerobot": []}
            for _ in range(args.repeats):
                for side, fn, n in (("ours", mine, n_mine), ("lerobot", other, n_other)):
                    t0 = time.perf_counter()
                    fn()
                    rates[side].append(n / (time.perf_counter() - t0))
            best = {k: max(v) for k, v in rates.items()}
            results[name] = {"samples_per_s": {k: round(v, 1) for k, v in best.items()},
                             "every_repeat": {k: [round(x, 1) for x in v] for k, v in rates.items()},
                             "ratio": round(best["ours"] / best["lerobot"], 2),
                             "lerobot_loading_share": round(other.loading_s / other.total_s, 3),
                             "parameters": {"ours": params_mine, "lerobot": params_other},
                             "batch_size": ocfg.batch_size}
            print(f"{name}: ours {best['ours']:.0f} samples/s, LeRobot {best['lerobot']:.0f} "
                  f"(x{results[name]['ratio']}; {100 * other.loading_s / other.total_s:.0f} % of "
                  f"LeRobot's step loads data); parameters {params_mine} / {params_other}",
                  flush=True)
    import lerobot

    write_report({"results": results, "target_ratio": TARGET,
                  "meets_target": {k: v["ratio"] >= TARGET for k, v in results.items()},
                  "lerobot": lerobot.__version__, "torch": torch.__version__, "threads": 1,
                  "demos": args.demos, "machine": machine(),
                  "note": "one thread each, alternated in one process, best of repeats; each "
                          "side's whole training step, data loading included"}, args.out)


if __name__ == "__main__":
    main()
