"""bimanual: the four-peg bimanual insertion benchmark (scene, controller, task, TorchRL env).

    from bimanual import make_env
    env = make_env("zero_noise")          # or "low_noise", "high_noise"
    env = make_env("high_noise", scene="realistic")   # the harder, realistic grasp
    td = env.rollout(10)

    import gymnasium                      # the same task as a Gymnasium env (bimanual.gym_env)
    env = gymnasium.make("bimanual/QuadInsert-v0", noise="high_noise", render_mode="rgb_array")
"""
from __future__ import annotations

from bimanual.cli import setup_process

# once per process, before MuJoCo or OpenGL load: headless EGL rendering unless MUJOCO_GL says
# otherwise, offline wandb, quiet third-party loggers. Nothing heavy loads here: a command
# line checks its settings before torch, TorchRL or MuJoCo (`bimanual.native`) are imported.
setup_process()

from bimanual.config import (EnvConfig, env_levels, load_env_config, scene_variants,  # noqa: E402
                             validate_env_config)

__all__ = ["make_env", "EnvConfig", "env_levels", "scene_variants", "load_env_config"]

GYM_ID = "bimanual/QuadInsert-v0"


def _register_gymnasium() -> None:
    """Register the Gymnasium id by its entry-point string: gymnasium's registry only (no
    torch, MuJoCo or env module loads until `gymnasium.make`); nothing without gymnasium."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:
        return
    if GYM_ID not in registry:
        register(id=GYM_ID, entry_point="bimanual.gym_env:QuadInsertEnv")


_register_gymnasium()


def make_env(noise: str | EnvConfig = "zero_noise", *, num_envs: int | None = None,
             horizon: int | str = "eval", seed: int | None = None, demos=None,
             overrides: list[str] | None = None, device: str = "cpu", progress: bool = True,
             expert_labels: bool = False, workers: int = 1, scene: str | None = None,
             step_count: bool = False):
    """A TorchRL env of the task at a noise level.

    noise: a level name (`env_levels()`) or a ready `EnvConfig`.
    num_envs: step that many simulations in one env (batch_size [num_envs]); None: unbatched.
    horizon: "eval" (2400 steps), "train" (1600) or a step count.
    demos: original demos (list or `.npz` path) whose post-grasp states start the episodes;
        default: a small cached pool generated on first use. A None entry is a demo the env
        was not given: drawing it fails (`bimanual.env.first_starts` says which are drawn).
    overrides: Hydra-style `key=value` strings on the env config, e.g. ["controller.kp=25"].
    expert_labels: add `expert_action` (the two-stage expert's noisy action) to every output.
    step_count: add `step_count`, the steps since each row's reset (TorchRL's `StepCounter`).
    workers: step the num_envs simulations in that many processes (`bimanual.parallel`).
    scene: the scene variant (`scene_variants()`) with a level name; default "reference".
    """
    import torch

    from bimanual import cpu_numerics
    from bimanual.course import OriginalDemo, load_demos
    from bimanual.demos import default_start_demos
    from bimanual.env import BimanualEnv

    cpu_numerics.warn_once()
    if isinstance(noise, EnvConfig):
        cfg = validate_env_config(noise)
        if overrides or scene:
            raise ValueError("give overrides or a scene with a level name, or edit the "
                             "EnvConfig directly")
    else:
        cfg = load_env_config(noise, overrides, **({"scene": scene} if scene else {}))
    if horizon == "eval":
        steps = cfg.task.eval_horizon
    elif horizon == "train":
        steps = cfg.task.train_horizon
    elif isinstance(horizon, int) and horizon >= 1:
        steps = horizon
    else:
        raise ValueError(f"horizon must be 'eval', 'train' or a positive int; got {horizon!r}")
    if torch.device(device).type != "cpu":
        raise ValueError(f"device={device!r}: the simulation runs on the CPU (device='cpu'); a "
                         f"policy on a GPU moves each observation there itself "
                         f"(algorithms.common.policy.ActingPolicy)")
    if demos is None:
        demos = default_start_demos(cfg, progress=progress)
    elif not isinstance(demos, (list, tuple)):
        demos = load_demos(demos)
    if not all(d is None or isinstance(d, OriginalDemo) for d in demos):
        raise TypeError("demos must be OriginalDemo objects (None for one the env may not draw) "
                        "or a path to an original-demo .npz")
    if workers > 1:
        import functools

        from bimanual.parallel import SplitEnv

        factory = functools.partial(BimanualEnv, cfg, list(demos), horizon=steps, seed=seed,
                                    device=device, expert_labels=expert_labels,
                                    step_count=step_count)
        return SplitEnv(factory, num_envs or 1, workers)
    return BimanualEnv(cfg, list(demos), num_envs=num_envs, horizon=steps, seed=seed,
                       device=device, expert_labels=expert_labels, step_count=step_count)
