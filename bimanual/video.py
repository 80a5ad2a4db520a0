"""Write a short video of the scripted pick-up and transfer (offscreen, MUJOCO_GL=egl).

    python -m bimanual.video --out outputs/videos/pickup.mp4 --seed 0 [--camera front]
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402,F401  (torch before MuJoCo's renderer)


def record_pickup(out: str, seed: int = 0, noise: str = "zero_noise", camera: str = "front",
                  fps: int = 30, width: int = 480, height: int = 352) -> int:
    import imageio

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
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimwrite(path, frames, fps=fps)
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
