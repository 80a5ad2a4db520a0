"""Policy videos end to end (top-level video.py): a tiny real run, one short rollout video and
its PNG strip, and a run directory without its checkpoint."""
import os
import subprocess
import sys

import imageio.v2 as imageio
import pytest

from helpers import ROOT, copy_smoke_data, train

pytestmark = pytest.mark.slow  # every test here trains a run or renders one (minutes)


def video(args, timeout=120):
    cmd = [sys.executable, str(ROOT / "video.py"), *args]
    env = dict(os.environ, WANDB_MODE="disabled", MUJOCO_GL="egl")
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def run(smoke_data, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("video")
    r = train(["algo=bc", f"hydra.run.dir={tmp}/run"], copy_smoke_data(smoke_data, tmp / "data"))
    assert r.returncode == 0, r.stdout + r.stderr
    return tmp / "run"


def test_one_short_rollout_gives_an_mp4_and_a_strip(run):
    r = video([f"run={run}", "rollouts=1", "max_steps=20", "every=2", "width=96", "height=64",
               "strip_frames=3"])
    assert r.returncode == 0, r.stdout + r.stderr
    out = run / "videos"
    mp4s, pngs = sorted(out.glob("rollout0_return*.mp4")), sorted(out.glob("rollout0_*_strip.png"))
    assert len(mp4s) == 1 and len(pngs) == 1, sorted(p.name for p in out.iterdir())
    assert mp4s[0].stem.endswith(("_success", "_fail")) and mp4s[0].stat().st_size > 0
    strip = imageio.imread(pngs[0])
    assert strip.shape[:2] == (64, 3 * 96)
    assert len(imageio.mimread(mp4s[0])) == 10  # 20 steps, every 2nd


def test_videos_show_the_scored_rollouts(run):
    """video.py replays the stored best evaluation's episodes (stochastic BC), rollout i as
    scored, even when it records fewer rollouts than were scored."""
    import json

    stored = json.loads((run / "results.json").read_text())["best"]["returns"]
    r = video([f"run={run}", "rollouts=1", "every=50", "width=32", "height=24",
               "strip_frames=2", f"out={run}/scored"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"return {stored[0]:.2f}," in r.stdout and "differ" not in r.stdout, r.stdout


def test_a_missing_checkpoint_is_named_and_nothing_is_written(run, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "config.yaml").write_text((run / "config.yaml").read_text())
    r = video([f"run={bare}", "rollouts=1", "max_steps=5"])
    assert r.returncode != 0 and "policy does not exist" in r.stderr, r.stdout + r.stderr
    r = video([f"run={tmp_path / 'empty'}", f"out={tmp_path / 'out'}"])
    assert r.returncode != 0 and "empty: no such directory" in r.stderr, r.stdout + r.stderr
    assert sorted(p.name for p in bare.iterdir()) == ["config.yaml"]
    assert not (tmp_path / "out").exists()


def test_eval_video_records_the_best_rollout_when_a_run_ends(smoke_data, tmp_path):
    r = train(["algo=bc", "eval.video=true", "eval.horizon=40", f"hydra.run.dir={tmp_path}/run"],
              copy_smoke_data(smoke_data, tmp_path / "data"))
    assert r.returncode == 0, r.stdout + r.stderr
    files = sorted(p.name for p in (tmp_path / "run" / "videos").iterdir())
    assert len(files) == 2 and files[0].startswith("rollout0_return") and files[0].endswith(".mp4")
    assert files[1].endswith("_strip.png")
