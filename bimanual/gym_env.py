"""Gymnasium adapter: the TorchRL env of one simulation behind `gymnasium.Env`.

    import gymnasium, bimanual
    env = gymnasium.make("bimanual/QuadInsert-v0", noise="high_noise", scene="realistic",
                         render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    frame = env.render()                    # (H, W, 3) uint8

`import bimanual` registers the id (by its entry-point string: nothing heavy loads until
`make`). The adapter drives `bimanual.env.BimanualEnv` (unbatched), so every rule is the TorchRL
env's own: the task's step, observation and reward, the episode flags of
`QuadInsert.status(horizon)` (terminated = success or divergence, truncated = the horizon
came first), the charge for a diverged step, the start-state draws and the noise streams.
`reset(seed=s)` seeds those streams exactly as `make_env(..., seed=s)` does, so the same seed
and actions give the same observations through both; `reset()` without a seed goes on with
the streams it has.

Spaces: the action is the TorchRL env's `Box(-100, 100, (18,), float32)` (per arm: 6-D delta
rotation, then velocity in m/s); the observation is `Box((36,), float32)`, the 6-D rotation
entries in [-1, 1] (entries of a rotation matrix) and the rest unbounded; with
`obs_type="lerobot"` a Dict of `agent_pos` (30) and `environment_state` (6), the split of the
LeRobot export, which LeRobot's evaluation maps to its two state inputs. `info` holds
`success` (also as `is_success`) and `unstable` (the physics diverged). After an episode ends,
call `reset()`.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bimanual.lerobot import ACT_NAMES, OBS_NAMES, split_observation

ENV_ID = "bimanual/QuadInsert-v0"
OBS_TYPES = ("state", "lerobot")  # one (36,) Box | LeRobot's agent_pos + environment_state
ACTION_BOUND = 100.0  # the TorchRL env's action_spec and the composer Task's action_spec


def observation_bounds() -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the 36-D observation: rotation-matrix entries in [-1, 1], else +-inf."""
    rot = np.array(["_goal_rot_" in name for name in OBS_NAMES])
    high = np.where(rot, 1.0, np.inf).astype(np.float32)
    return -high, high


class QuadInsertEnv(gym.Env):
    """The four-peg bimanual insertion task at one noise level (see the module docstring).

    noise: a level name (`bimanual.env_levels()`); scene: a scene variant (default reference);
    horizon: "eval" (2400 steps), "train" (1600) or a step count; demos: original demos (list
    or `.npz` path) whose post-grasp states start episodes (default: the cached start pool);
    overrides: `key=value` strings on the env config; render_mode: None or "rgb_array";
    camera, width, height: what `render()` shows (default: the scene's render size)."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, noise: str = "zero_noise", scene: str | None = None,
                 horizon: int | str = "eval", demos=None, overrides: list[str] | None = None,
                 render_mode: str | None = None, camera: str = "front",
                 width: int | None = None, height: int | None = None, obs_type: str = "state"):
        from bimanual import make_env

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; valid: None, "
                             f"{', '.join(self.metadata['render_modes'])}")
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type={obs_type!r}; valid: {', '.join(OBS_TYPES)}")
        self.obs_type = obs_type
        self._env = make_env(noise, horizon=horizon, demos=demos, overrides=overrides,
                             scene=scene, progress=False)
        physics = self._env.cfg.scene.physics
        self.control_period_s = physics.timestep * physics.n_substeps
        self.metadata = dict(self.metadata, render_fps=1.0 / self.control_period_s)
        self.render_mode, self.camera, self.width, self.height = render_mode, camera, width, height
        self.horizon = self._max_episode_steps = self._env.horizon  # the latter: LeRobot reads it
        low, high = observation_bounds()
        self.observation_space = spaces.Box(low, high, (len(OBS_NAMES),), np.float32)
        if obs_type == "lerobot":
            (sl, el), (sh, eh) = split_observation(low), split_observation(high)
            self.observation_space = spaces.Dict({
                "agent_pos": spaces.Box(sl, sh, sl.shape, np.float32),
                "environment_state": spaces.Box(el, eh, el.shape, np.float32)})
        self.action_space = spaces.Box(-ACTION_BOUND, ACTION_BOUND, (len(ACT_NAMES),), np.float32)
        self._closed = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode; `seed` reseeds its start draws and noise as `make_env(seed=)` does."""
        super().reset(seed=seed)
        if seed is not None:
            self._env.reseed(np.random.SeedSequence(seed))
        td = self._env.reset()
        return self._obs(td), self._info(td)

    def step(self, action):
        import torch
        from tensordict import TensorDict

        act = torch.as_tensor(np.asarray(action, dtype=np.float32).reshape(len(ACT_NAMES)))
        out = self._env.step(TensorDict({"action": act}, batch_size=[]))["next"]
        return (self._obs(out), float(out["reward"].item()), bool(out["terminated"].item()),
                bool(out["truncated"].item()), self._info(out))

    def render(self):
        """An RGB frame (H, W, 3) uint8 with render_mode="rgb_array"; None otherwise."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the env with "
                            "render_mode='rgb_array'")
            return None
        return np.array(self._env.render(camera=self.camera, width=self.width,
                                         height=self.height), dtype=np.uint8)

    def close(self):
        if not self._closed:
            self._env.close()
            self._closed = True

    def _obs(self, td):
        obs = td["observation"].numpy().astype(np.float32, copy=True)
        if self.obs_type == "lerobot":
            state, env_state = split_observation(obs)
            return {"agent_pos": state, "environment_state": env_state}
        return obs

    @staticmethod
    def _info(td) -> dict:
        success = bool(td["success"].item())  # `is_success`: the name LeRobot's evaluation reads
        return {"success": success, "is_success": success, "unstable": bool(td["unstable"].item())}
