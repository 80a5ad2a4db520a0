"""A LeRobot policy (a `pretrained_model` folder that `lerobot-train` saved) acting under the
benchmark's protocol: `evaluate.py policy=lerobot:<folder>`.

It feeds the policy what LeRobot's own evaluation feeds it: the observation split as the
export splits it (`observation.state`, `observation.environment_state`), the task string, then
the folder's pre-processor (normalisation), `select_action` (which keeps its action chunk's
queue per rollout row) and the post-processor (unnormalisation). LeRobot (Python >= 3.12) must
be importable: the interop venv has it beside this project (tests/interop/lerobot_venv.py).

A LeRobot policy draws its randomness (Diffusion's noise) from torch's global generator, not
from the benchmark's per-rollout streams; `reset` seeds that generator from the rollouts'
seeds, so a run is repeatable, but rollout i depends on the batch it is stepped in.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bimanual.lerobot import TASK, split_observation

NEEDS = ("LeRobot is not importable here: run this with the interop venv's python "
         "(`python tests/interop/lerobot_venv.py` builds it and prints its path), e.g. "
         "`.venv-lerobot/bin/python evaluate.py policy=lerobot:<pretrained_model folder>`")


class LeRobotPolicy:
    """`reset(n, seeds)` / `act(obs (n, 36)) -> (n, 18)` over a LeRobot pretrained folder."""

    def __init__(self, folder: str | Path, device: str = "cpu"):
        folder = Path(folder)
        if not (folder / "config.json").is_file() or not (folder / "model.safetensors").is_file():
            raise ValueError(f"{folder} is not a LeRobot pretrained_model folder (config.json and "
                             f"model.safetensors): lerobot-train saves one under "
                             f"<output_dir>/checkpoints/<step>/pretrained_model")
        try:
            import torch
            from lerobot.configs.policies import PreTrainedConfig
            from lerobot.policies.factory import get_policy_class, make_pre_post_processors
        except ImportError as err:
            raise ValueError(f"{NEEDS} ({err})") from None
        self.torch = torch
        config = PreTrainedConfig.from_pretrained(folder)
        config.device = device
        self.policy = get_policy_class(config.type).from_pretrained(folder, config=config)
        self.policy.eval()
        self.pre, self.post = make_pre_post_processors(
            self.policy.config, pretrained_path=str(folder),
            preprocessor_overrides={"device_processor": {"device": device}})
        self.device = device
        self.files = sorted(p for p in folder.iterdir() if p.is_file())
        self.description = f"LeRobot {config.type} policy from {folder}"

    def reset(self, n: int, seeds=None) -> None:
        self.n = n
        self.policy.reset()
        for step in (self.pre, self.post):
            step.reset()
        if seeds is not None:
            self.torch.manual_seed(int(np.random.SeedSequence(list(map(int, seeds))).generate_state(1)[0]))

    def act(self, obs: np.ndarray) -> np.ndarray:
        torch = self.torch
        state, env_state = split_observation(np.asarray(obs, dtype=np.float32))
        batch = {"observation.state": torch.from_numpy(np.ascontiguousarray(state)),
                 "observation.environment_state": torch.from_numpy(np.ascontiguousarray(env_state)),
                 "task": [TASK] * len(state)}
        with torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(batch)))
        return action.detach().to("cpu", torch.float32).numpy()
