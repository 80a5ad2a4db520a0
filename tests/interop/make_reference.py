"""Write the small reference dataset with LeRobot's own writer (run by the interop venv's
Python): our feature set, two short episodes of fixed values. The fast suite compares our
export's layout and schema with it (tests/test_lerobot_export.py).

    .venv-lerobot/bin/python tests/interop/make_reference.py tests/data/lerobot_v3_reference

The feature set, task and robot type come from bimanual/lerobot.py, loaded as a file (that
module needs only numpy; the package itself is not installed in LeRobot's venv).
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LENGTHS = (3, 2)
FPS = 111


def ours():
    spec = importlib.util.spec_from_file_location("bimanual_lerobot", ROOT / "bimanual" / "lerobot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(out: str) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    lr = ours()
    feats = {k: dict(v, shape=tuple(v["shape"])) for k, v in lr.features().items()
             if k not in lr.INDEX_FEATURES}
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    ds = LeRobotDataset.create("local/bimanual_reference", fps=FPS, features=feats, root=out,
                               robot_type=lr.ROBOT_TYPE, use_videos=False)
    for ep, n in enumerate(LENGTHS):
        for t in range(n):
            ds.add_frame({
                "observation.state": np.linspace(-1, 1, 30, dtype=np.float32) * (ep + 1) + t,
                "observation.environment_state": np.linspace(0, 2, 6, dtype=np.float32) * (ep + 1) - t,
                "action": np.linspace(0, 1, 18, dtype=np.float32) - t,
                "next.reward": np.array([0.5 * t - ep], dtype=np.float32),
                "next.done": np.array([t == n - 1]),
                "task": lr.TASK,
            })
        ds.save_episode()
    ds.finalize()
    print(f"wrote {out}: {sum(LENGTHS)} frames in {len(LENGTHS)} episodes")


if __name__ == "__main__":
    main(sys.argv[1])
