"""Offscreen videos (MUJOCO_GL=egl): the scripted pick-up, and the frame helpers that the
policy videos of a training run (top-level `video.py`) write with.

    python -m bimanual.video --out outputs/videos/pickup.mp4 --seed 0 [--camera front]

Policy videos need a trained policy, which only the top-level scripts can restore
(`algorithms.common.restore`; this package knows nothing above it), so they live in
`python video.py run=<run dir>`.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch  # noqa: F401  (torch before MuJoCo's renderer)


def write_video(path: str | Path, frames, fps: int) -> Path:
    """Write RGB frames (each (H, W, 3) uint8) as an mp4; creates the parent folder."""
    import imageio

    if len(frames) == 0:
        raise ValueError(f"{path}: no frames to write")
    from bimanual.files import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as tmp:  # a killed writer leaves no short video under the name
        imageio.mimwrite(tmp, list(frames), fps=fps)
    return path


def frame_strip(frames, n: int = 4) -> np.ndarray:
    """`n` frames evenly spaced from first to last, side by side: (H, n * W, 3)."""
    if len(frames) == 0 or n < 1:
        raise ValueError(f"frame_strip needs frames and n >= 1 (got {len(frames)} frames, n={n})")
    idx = np.linspace(0, len(frames) - 1, n).round().astype(int)
    return np.concatenate([frames[i] for i in idx], axis=1)


def write_png(path: str | Path, image: np.ndarray) -> Path:
    import imageio

    from bimanual.files import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as tmp:
        imageio.imwrite(tmp, image)
    return path


def record_pickup(out: str, seed: int = 0, noise: str = "zero_noise", camera: str = "front",
                  fps: int = 30, width: int = 480, height: int = 352) -> int:
    from bimanual.config import load_env_config
    from bimanual.expert import WaypointExpert
    from bimanual.sim import Simulation

    cfg = load_env_config(noise)
    sim = Simulation(cfg.scene)
    expert = WaypointExpert(sim, cfg)
    every = max(1, round(1.0 / (fps * sim.control_dt)))
    frames = []
    count = [0]

    def grab():
        count[0] += 1
        if count[0] % every == 0:
            frames.append(sim.physics.render(height, width, camera_id=camera))

    expert.on_step = grab
    expert.original_demo(seed)
    write_video(out, frames, fps)
    return len(frames)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="outputs/videos/pickup.mp4")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--env", default="zero_noise")
    p.add_argument("--camera", default="front", choices=["front", "pegs"])
    p.add_argument("--fps", type=int, default=30)
    args = p.parse_args(argv)
    n = record_pickup(args.out, args.seed, args.env, args.camera, args.fps)
    print(f"wrote {n} frames to {args.out}")


if __name__ == "__main__":
    main()
