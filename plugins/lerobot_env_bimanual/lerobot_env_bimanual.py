"""The benchmark's task for LeRobot's evaluation:

    lerobot-eval --env.type=bimanual [--env.noise=high_noise] --policy.path=<pretrained_model> \
        --eval.n_episodes=10 --eval.batch_size=10

LeRobot builds it with `gymnasium.make("bimanual/QuadInsert-v0", obs_type="lerobot", ...)`
(`bimanual.gym_env`): observations as `agent_pos` (30) and `environment_state` (6), the split of
the benchmark's LeRobot export, so a policy `lerobot-train` trained on that export acts here as
it is; `info["is_success"]` every step; episodes end at success or at the horizon (2400 steps,
the protocol's). LeRobot seeds episode k's start draw and noise with its own seeds, so its
rollouts are not the protocol's (`evaluate.py policy=lerobot:<folder>` runs those); over enough
episodes the success rates agree.
"""
from __future__ import annotations

from dataclasses import dataclass

from lerobot.envs.configs import EnvConfig


@EnvConfig.register_subclass("bimanual")
@dataclass
class BimanualEnv(EnvConfig):
    task: str | None = "QuadInsert-v0"
    fps: int = 111          # one control step is 9 ms; LeRobot's fps is an integer (the export's)
    noise: str = "zero_noise"  # the benchmark's noise level: zero_noise | low_noise | high_noise
    scene: str | None = None   # the scene variant (None: the reference scene)
    horizon: int = 2400        # control steps per episode at most (the protocol's evaluation)

    @property
    def gym_id(self) -> str:
        return f"bimanual/{self.task}"  # `import bimanual` registers it

    @property
    def gym_kwargs(self) -> dict:
        return {"noise": self.noise, "scene": self.scene, "horizon": self.horizon,
                "obs_type": "lerobot"}
