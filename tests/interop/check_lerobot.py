"""Run by LeRobot's own Python (the interop venv): load an export with `LeRobotDataset` and
compare every value with the source arrays.

    <lerobot venv>/bin/python tests/interop/check_lerobot.py <dataset folder> <source .npz>

The .npz holds the exported episodes as the benchmark stores them: observation, action, reward,
done, lengths, and `task`, `fps`. Prints one line per check and "interop: ok" at the end;
any mismatch raises (non-zero exit status).
"""
from __future__ import annotations

import os
import sys

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

from bimanual.lerobot import split_observation  # noqa: E402  (the interop venv has both)

CHUNK = 8


def main(root: str, source: str) -> None:
    src = np.load(source)
    obs, act, rew, done = src["observation"], src["action"], src["reward"], src["done"]
    state, env_state = split_observation(obs)
    lengths, task, fps = src["lengths"], str(src["task"]), int(src["fps"])
    n = len(obs)
    ends = np.cumsum(lengths)
    episode = np.repeat(np.arange(len(lengths)), lengths)
    frame = np.concatenate([np.arange(k) for k in lengths])

    ds = LeRobotDataset("local/bimanual", root=root)
    assert len(ds) == n and ds.num_episodes == len(lengths), (len(ds), ds.num_episodes)
    assert ds.fps == fps, ds.fps
    print(f"loaded {ds.num_episodes} episodes, {len(ds)} frames at fps {ds.fps}")
    for i in range(n):
        item = ds[i]
        np.testing.assert_array_equal(item["observation.state"].numpy(), state[i])
        np.testing.assert_array_equal(item["observation.environment_state"].numpy(), env_state[i])
        np.testing.assert_array_equal(item["action"].numpy(), act[i])
        assert item["next.reward"].item() == rew[i], (i, item["next.reward"], rew[i])
        assert bool(item["next.done"].item()) == bool(done[i]), i
        assert item["episode_index"].item() == episode[i] and item["frame_index"].item() == frame[i]
        assert item["index"].item() == i and item["task_index"].item() == 0
        assert item["timestamp"].item() == np.float32(frame[i] / fps), i
        assert item["task"] == task, (i, item["task"])
    print(f"every frame equal to the source: observation.state, observation.environment_state, "
          f"action, next.reward, next.done, "
          f"indices, timestamps; task {task!r}")
    names = ds.meta.features["observation.state"]["names"]
    env_names = ds.meta.features["observation.environment_state"]["names"]
    assert len(names) == 30 and len(env_names) == 6
    assert ds.meta.features["action"]["shape"] in ((18,), [18])
    for key, x in (("observation.state", state), ("observation.environment_state", env_state)):
        np.testing.assert_allclose(ds.meta.stats[key]["mean"], x.mean(0, dtype=np.float64),
                                   rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(ds.meta.stats["action"]["std"], act.std(0, dtype=np.float64),
                               rtol=1e-6, atol=1e-9)
    print("stats: mean and std match")

    chunked = LeRobotDataset("local/bimanual", root=root,
                             delta_timestamps={"action": [k / fps for k in range(CHUNK)]})
    for i in [0, 1, int(ends[0]) - CHUNK, int(ends[0]) - 3, int(ends[0]) - 1, int(ends[0]), n - 1]:
        item = chunked[i]
        a, pad = item["action"], item["action_is_pad"]
        assert tuple(a.shape) == (CHUNK, 18) and tuple(pad.shape) == (CHUNK,), (a.shape, pad.shape)
        end = int(ends[episode[i]])
        want_pad = np.arange(i, i + CHUNK) >= end
        assert pad.dtype == torch.bool and np.array_equal(pad.numpy(), want_pad), (i, pad)
        rows = np.minimum(np.arange(i, i + CHUNK), end - 1)
        np.testing.assert_array_equal(a.numpy(), act[rows])
    print(f"delta_timestamps: ({CHUNK}, 18) action chunks with action_is_pad at episode ends")
    print("interop: ok")


if __name__ == "__main__":
    main(*sys.argv[1:3])
