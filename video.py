"""Videos of a trained policy: evaluation rollouts of a training run, rendered offscreen.

    python video.py run=outputs/runs/bc/zero_noise/paper/demos200_seed0      # 3 rollouts, policy/
    python video.py run=<run dir> rollouts=1 camera=pegs ckpt=last max_steps=300

The policy comes back through `algorithms.common.restore` (the one restore path) and is
rolled out with the evaluation protocol (`run_evaluation`) in the run's env, from the run's
evaluation starts, seeded as the stored evaluation: with the run's horizon, rollout i is
rollout i of that evaluation. Each rollout i gives
`<out>/rollout{i}_return{R}_{success|fail}.mp4` and a PNG strip of `strip_frames` frames side
by side (`..._strip.png`) for reports; `out` defaults to `<run>/videos`. Settings and their
defaults: `conf/video/config.yaml` (`python video.py --help`). A bad run directory is an
error naming the missing file, and nothing is written. The scripted pick-up video is
`python -m bimanual.video`.
"""
from __future__ import annotations

import bimanual  # noqa: F401  (first: pins the CPU numerics before numpy and torch load)

from pathlib import Path

# light imports only: `--help` and a bad setting answer before torch or MuJoCo load
from omegaconf import DictConfig

from algorithms.common.run_settings import ConfigError, check_run_folder
from bimanual import cli
from bimanual.config import CONF_ROOT


def check_settings(cfg: DictConfig) -> None:
    for key in ("rollouts", "every", "width", "height", "strip_frames"):
        if int(cfg[key]) < 1:
            raise ConfigError(f"{key}={cfg[key]} must be >= 1")
    for key in ("max_steps", "fps"):
        if cfg[key] is not None and int(cfg[key]) < 1:
            raise ConfigError(f"{key}={cfg[key]} must be >= 1 or null")


def record_run(cfg: DictConfig) -> list[dict]:
    """Roll the run's policy out `rollouts` times, rendering every `every`-th step; write one
    mp4 and one PNG strip per rollout. Returns per rollout its return, success and files."""
    check_settings(cfg)
    run_dir = Path(str(cfg.run))
    check_run_folder(run_dir, str(cfg.ckpt))
    # the heavy libraries, now that the settings are known to work
    from algorithms.common.evaluation import scheduled_evaluation
    from algorithms.common.numerics import device_record
    from algorithms.common.restore import restore_policy, why_not
    from algorithms.common.run_data import evaluation_starts
    from bimanual import make_env, provenance
    from bimanual.video import frame_strip, write_png, write_video

    algo, run_cfg, env_cfg, stored = restore_policy(run_dir, str(cfg.ckpt), cfg.device)
    n, every = int(cfg.rollouts), int(cfg.every)
    # the stored evaluation's streams (as evaluate.py): rollout i reproduces its rollout i
    seed, k = int(run_cfg.seed), int(stored.get("eval_index", 0))
    starts = evaluation_starts(run_cfg, env_cfg, run_dir, str(run_cfg.eval.starts), seed, k, n)
    horizon = int(cfg.max_steps or run_cfg.eval.horizon)
    if every > horizon:
        raise ConfigError(f"every={every} is more than the {horizon} steps a rollout has here "
                          f"(max_steps / the run's eval.horizon): no frame would be kept; "
                          f"use every<={horizon}")
    env = make_env(env_cfg, num_envs=n, horizon=horizon, demos=starts.demos, progress=False)
    cameras = env.cameras()
    if str(cfg.camera) not in cameras:
        env.close()
        raise ConfigError(f"camera={cfg.camera!r} is not a camera of the scene; valid: "
                          f"{', '.join(cameras)}")

    frames: list[list] = [[] for _ in range(n)]  # per rollout: (control step, frame)
    step = [0]

    def grab(_env_steps: int) -> None:
        step[0] += 1
        if step[0] % every == 0:
            for i in range(n):
                frames[i].append((step[0], env.render(i, str(cfg.camera), int(cfg.width),
                                                      int(cfg.height))))

    stored_returns = stored.get("returns") or []
    kept = min(n, len(stored_returns))  # rollout i is the scored rollout i, whatever n
    ev = scheduled_evaluation(env, algo.acting_policy(), seed, k, keep_samples=False, on_step=grab)
    for i in range(n):  # a rollout that ended before its first frame: its last state (held)
        if not any(t <= ev["lengths"][i] for t, _ in frames[i]):
            frames[i].insert(0, (ev["lengths"][i], env.render(i, str(cfg.camera), int(cfg.width),
                                                              int(cfg.height))))
    fps = int(cfg.fps or max(1, round(1.0 / (every * env.tasks[0].sim.control_dt))))
    out = Path(str(cfg.out)) if cfg.out is not None else run_dir / "videos"
    written = []
    for i in range(n):
        # a rollout that ended early is held by the env until the last one ends: cut it there
        clip = [f for t, f in frames[i] if t <= ev["lengths"][i]]
        ret, ok = ev["returns"][i], bool(ev["successes"][i])
        stem = f"rollout{i}_return{ret:.1f}_{'success' if ok else 'fail'}"
        mp4 = write_video(out / f"{stem}.mp4", clip, fps)
        png = write_png(out / f"{stem}_strip.png", frame_strip(clip, int(cfg.strip_frames)))
        written.append({"rollout": i, "return": ret, "success": ok, "length": ev["lengths"][i],
                        "frames": len(clip), "video": str(mp4), "strip": str(png)})
        if horizon != int(run_cfg.eval.horizon):
            scored = (f"the first {horizon} steps of the scored evaluation's rollout {i}, cut "
                      f"short by max_steps: not the scored rollout" if i < kept else
                      f"a new rollout, cut short by max_steps")
        else:
            scored = (f"the scored evaluation's rollout {i}" if i < kept else
                      f"a new rollout: the evaluation scored {len(stored_returns)}")
        print(f"{mp4}: {len(clip)} frames at {fps} fps, return {ret:.2f}, "
              f"{'success' if ok else 'no success'} ({scored})")
    if n > kept and kept:
        print(f"note: rollouts {kept}-{n - 1} go beyond the {kept} the evaluation scored: they "
              f"come from the same streams but no stored number describes them")
    if horizon == int(run_cfg.eval.horizon) and kept and \
            [w["return"] for w in written[:kept]] != stored_returns[:kept]:
        print(f"note: these rollouts differ from the stored evaluation's first {kept} (returns "
              f"{', '.join(f'{r:.2f}' for r in stored_returns[:kept])}): "
              + "; ".join(why_not(stored, provenance.code_version(), device_record(algo.device))))
    return written


@cli.hydra_entry(CONF_ROOT / "video", "python video.py", __doc__)
def main(cfg: DictConfig) -> None:
    cli.run_task(record_run, cfg)  # ConfigError, DatasetError: one line, nothing written


if __name__ == "__main__":
    main()
