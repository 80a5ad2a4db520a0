"""Run by the interop venv: one episode of the benchmark's Gymnasium env (obs_type="lerobot",
what `lerobot-eval --env.type=bimanual` builds) from reset(seed=S), acted by a LeRobot policy
through `bimanual.lerobot_policy`; prints the episode's summed reward and success as JSON.

    <interop python> tests/interop/episode_return.py <pretrained_model folder> <seed>
"""
from __future__ import annotations

import json
import sys

import bimanual  # noqa: F401  (first: pins the CPU numerics; registers the Gymnasium id)
import gymnasium as gym
import numpy as np

from bimanual.lerobot import join_observation
from bimanual.lerobot_policy import LeRobotPolicy


def main(folder: str, seed: str) -> None:
    env = gym.make("bimanual/QuadInsert-v0", obs_type="lerobot", disable_env_checker=True)
    policy = LeRobotPolicy(folder)
    policy.reset(1)
    obs, info = env.reset(seed=int(seed))
    total, done, steps = 0.0, False, 0
    while not done:
        whole = join_observation(obs["agent_pos"][None], obs["environment_state"][None])
        obs, reward, terminated, truncated, info = env.step(policy.act(whole)[0])
        total += reward
        steps += 1
        done = terminated or truncated
    print(json.dumps({"sum_reward": total, "success": bool(info["is_success"]), "steps": steps}))


if __name__ == "__main__":
    main(*sys.argv[1:3])
