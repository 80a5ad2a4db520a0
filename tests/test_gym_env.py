"""The Gymnasium env: registered by `import bimanual` without loading anything heavy, Gymnasium's
own checker, RGB frames, and the TorchRL env's observations for the same seed and actions."""
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from bimanual import GYM_ID, make_env
from bimanual.gym_env import QuadInsertEnv, observation_bounds  # noqa: E402
from bimanual.lerobot import OBS_NAMES  # noqa: E402
from helpers import ROOT  # noqa: E402

# what Gymnasium's checker says of any unbounded observation or an action range beyond [-1, 1]
KNOWN_WARNINGS = ("minimum value is -infinity", "maximum value is infinity",
                  "symmetric and normalized space")


def small_actions(steps: int, seed: int = 0) -> np.ndarray:
    """(steps, 18): per arm the identity 6-D rotation and a small velocity (m/s)."""
    rng = np.random.default_rng(seed)
    a = np.tile(np.array([1, 0, 0, 1, 0, 0, 0, 0, 0] * 2, dtype=np.float32), (steps, 1))
    a[:, [6, 7, 8, 15, 16, 17]] = rng.normal(0, 0.01, (steps, 6))
    return a


def test_import_registers_the_id_without_heavy_modules():
    code = ("import sys, bimanual; from gymnasium.envs.registration import registry; "
            f"print({GYM_ID!r} in registry, registry[{GYM_ID!r}].entry_point, "
            "sorted(m for m in ('torch', 'torchrl', 'tensordict', 'mujoco', 'dm_control', "
            "'bimanual.gym_env', 'bimanual.env') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "bimanual.gym_env:QuadInsertEnv", "[]"]


def test_spaces_and_bounds():
    low, high = observation_bounds()
    rot = [i for i, name in enumerate(OBS_NAMES) if "_goal_rot_" in name]
    assert len(rot) == 12 and (high[rot] == 1).all() and (low[rot] == -1).all()
    assert np.isinf(np.delete(high, rot)).all() and np.isinf(np.delete(low, rot)).all()


def test_gymnasium_check_env_and_rgb_frames(demos):
    env = gym.make(GYM_ID, noise="zero_noise", demos=demos, render_mode="rgb_array",
                   width=96, height=72)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from gymnasium.utils.env_checker import check_env

        check_env(env.unwrapped)
    unexpected = [str(w.message) for w in caught
                  if not any(k in str(w.message) for k in KNOWN_WARNINGS)]
    assert not unexpected, unexpected
    assert env.observation_space.shape == (36,) and env.action_space.shape == (18,)
    assert env.action_space.low.min() == -100 and env.action_space.high.max() == 100
    assert env.metadata["render_fps"] == pytest.approx(1 / 0.009)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs in env.observation_space and info == {
        "success": False, "is_success": False, "unstable": False}
    frame = env.render()
    assert frame.shape == (72, 96, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()
    env.close()  # twice is fine
    with pytest.raises(ValueError, match="render_mode='human'; valid: None, rgb_array"):
        QuadInsertEnv("zero_noise", demos=demos, render_mode="human")


def test_same_seed_and_actions_give_the_torchrl_envs_observations(demos):
    """Two episodes (the second from an unseeded reset) through both adapters, high noise."""
    steps, seed = 12, 7
    actions = small_actions(2 * steps)
    ref = make_env("high_noise", demos=demos, seed=seed, progress=False)
    env = gym.make(GYM_ID, noise="high_noise", demos=demos)
    for episode in range(2):
        td = ref.reset()
        obs, _ = env.reset(seed=seed if episode == 0 else None)
        np.testing.assert_array_equal(obs, td["observation"].numpy())
        for a in actions[episode * steps:(episode + 1) * steps]:
            nxt = ref.step(TensorDict({"action": torch.from_numpy(a)}, []))["next"]
            obs, reward, terminated, truncated, info = env.step(a)
            np.testing.assert_array_equal(obs, nxt["observation"].numpy())
            assert reward == nxt["reward"].item()
            assert (terminated, truncated) == (nxt["terminated"].item(), nxt["truncated"].item())
            assert info == {"success": nxt["success"].item(), "is_success": nxt["success"].item(),
                            "unstable": nxt["unstable"].item()}
    first, _ = env.reset(seed=seed)
    again, _ = env.reset(seed=seed)
    other, _ = env.reset(seed=seed + 1)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)  # observation noise from another stream
    env.close()


def test_lerobots_observation_is_the_exports_split_of_the_same_observation(demos):
    """obs_type="lerobot" (what `lerobot-eval --env.type=bimanual` makes): agent_pos and
    environment_state, the LeRobot export's two state features, of the same observation."""
    from bimanual.lerobot import ENV_STATE_NAMES, STATE_NAMES, join_observation

    plain = gym.make(GYM_ID, demos=demos, horizon=5)
    split = gym.make(GYM_ID, demos=demos, horizon=5, obs_type="lerobot")
    assert set(split.observation_space.spaces) == {"agent_pos", "environment_state"}
    assert split.observation_space["agent_pos"].shape == (len(STATE_NAMES),)
    assert split.observation_space["environment_state"].shape == (len(ENV_STATE_NAMES),)
    assert split.unwrapped._max_episode_steps == 5  # LeRobot's episode limit: the horizon
    a, _ = plain.reset(seed=3)
    b, _ = split.reset(seed=3)
    for action in small_actions(5):
        np.testing.assert_array_equal(a, join_observation(b["agent_pos"], b["environment_state"]))
        a, _, _, truncated, _ = plain.step(action)
        b, _, _, truncated_b, info = split.step(action)
        assert isinstance(info["is_success"], bool)
    assert truncated and truncated_b
    with warnings.catch_warnings(record=True) as caught:  # Gymnasium's checker on the Dict
        warnings.simplefilter("always")
        from gymnasium.utils.env_checker import check_env

        check_env(split.unwrapped)
    assert not [str(w.message) for w in caught
                if not any(k in str(w.message) for k in KNOWN_WARNINGS)]
    with pytest.raises(ValueError, match="obs_type='pixels'; valid: state, lerobot"):
        QuadInsertEnv(obs_type="pixels")
