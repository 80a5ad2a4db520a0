"""Checked by LeRobot itself (marked interop: `make test-interop`; not part of `make test`):
LeRobot 0.7.1, in the interop venv (Python 3.12, LeRobot beside this project), loads our export
offline and every value equals the source dataset's; the committed reference copy is what
LeRobot's writer makes today; its trainers take the export as it is, and what they save is
scored under the benchmark's protocol."""
import os
import subprocess

import numpy as np
import pytest

from bimanual.config import load_env_config
from bimanual.dataset import dataset_dir, load_dataset
from bimanual.demos import build_dataset
from bimanual.export import main as export_main
from bimanual.lerobot import TASK, fps_of
from helpers import ROOT
from interop import lerobot_venv
from interop.layout import layout

pytestmark = [pytest.mark.interop, pytest.mark.slow]
HERE = ROOT / "tests" / "interop"


@pytest.fixture(scope="module")
def lerobot_python(request):
    """LeRobot's Python (built on first use: minutes, network-bound). Only when asked for with
    `-m interop`, so a plain `pytest` never starts the install."""
    if "interop" not in (request.config.option.markexpr or ""):
        pytest.skip("LeRobot's own checks run with -m interop (make test-interop)")
    return lerobot_venv.ensure()


def run(python, script, *args, tmp):
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_HOME=str(tmp / "hf"), PYTHONWARNINGS="ignore")
    got = subprocess.run([str(python), str(HERE / script), *map(str, args)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=900)
    print(got.stdout)
    return got


def test_lerobot_loads_our_export_value_for_value(lerobot_python, tmp_path):
    cfg = load_env_config("high_noise")
    build_dataset(cfg, "train", 2, tmp_path / "ds", tmp_path / "orig", workers=1, progress=False)
    export_main(["env=high_noise", f"root={tmp_path / 'ds'}", f"originals={tmp_path / 'orig'}",
                 "format=lerobot", f"out={tmp_path / 'lerobot'}"])
    ds = load_dataset(dataset_dir(tmp_path / "ds", "high_noise", "train", "reference"))
    td = ds.data
    np.savez(tmp_path / "source.npz", observation=td["observation"].numpy(),
             action=td["action"].numpy(), reward=td["next", "reward"].numpy()[:, 0],
             done=td["next", "done"].numpy()[:, 0], lengths=np.array(ds.meta["lengths"]),
             task=TASK, fps=fps_of(ds.meta["config"]))
    got = run(lerobot_python, "check_lerobot.py", tmp_path / "lerobot", tmp_path / "source.npz",
              tmp=tmp_path)
    assert got.returncode == 0 and "interop: ok" in got.stdout, got.stdout + got.stderr[-4000:]


def test_reference_copy_is_what_lerobot_writes(lerobot_python, tmp_path):
    got = run(lerobot_python, "make_reference.py", tmp_path / "ref", tmp=tmp_path)
    assert got.returncode == 0, got.stdout + got.stderr[-4000:]
    assert layout(tmp_path / "ref") == layout(ROOT / "tests" / "data" / "lerobot_v3_reference")


def lerobot_train(python, export, policy: list[str], out, tmp):
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_HOME=str(tmp / "hf"), PYTHONWARNINGS="ignore")
    cmd = [str(python.parent / "lerobot-train"), "--dataset.repo_id=local/bimanual",
           f"--dataset.root={export}", "--policy.push_to_hub=false", "--policy.device=cpu",
           "--steps=2", "--batch_size=4", "--save_freq=2", "--log_freq=1", "--num_workers=0",
           f"--output_dir={out}", *policy]
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)


def test_lerobot_trains_act_and_diffusion_on_our_export_and_we_score_them(lerobot_python, tmp_path):
    """`lerobot-train` takes the export as it is (its ACT and Diffusion need an image or
    observation.environment_state), and `evaluate.py policy=lerobot:<folder>` scores what it
    saved under the benchmark's protocol, in the same venv."""
    import json

    cfg = load_env_config("zero_noise")
    build_dataset(cfg, "train", 2, tmp_path / "ds", tmp_path / "orig", workers=1, progress=False)
    export_main(["env=zero_noise", f"root={tmp_path / 'ds'}", f"originals={tmp_path / 'orig'}",
                 "format=lerobot", f"out={tmp_path / 'lerobot'}"])
    small = {"act": ["--policy.type=act", "--policy.dim_model=32", "--policy.n_heads=2",
                     "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1",
                     "--policy.n_vae_encoder_layers=1", "--policy.chunk_size=8",
                     "--policy.n_action_steps=4"],
             "diffusion": ["--policy.type=diffusion", "--policy.down_dims=[16, 32]",
                           "--policy.num_inference_steps=2", "--policy.n_action_steps=8"]}
    for name, policy in small.items():
        got = lerobot_train(lerobot_python, tmp_path / "lerobot", policy, tmp_path / name, tmp_path)
        assert got.returncode == 0, got.stdout[-2000:] + got.stderr[-4000:]
        folder = tmp_path / name / "checkpoints" / "last" / "pretrained_model"
        assert (folder / "model.safetensors").is_file(), sorted(p.name for p in folder.iterdir())
        env = dict(os.environ, HF_HUB_OFFLINE="1", WANDB_MODE="disabled", PYTHONWARNINGS="ignore")
        ev = subprocess.run([str(lerobot_python), str(ROOT / "evaluate.py"), f"policy=lerobot:{folder}",
                             "rollouts=1", f"out={tmp_path / name / 'scored'}", f"label=lerobot_{name}",
                             "budget=smoke"], cwd=ROOT, env=env, capture_output=True, text=True,
                            timeout=900)
        assert ev.returncode == 0, ev.stdout[-2000:] + ev.stderr[-4000:]
        record = json.loads((tmp_path / name / "scored" / "results.json").read_text())
        assert record["algorithm"] == f"lerobot_{name}" and record["horizon"] == 2400
        assert record["external"]["policy"] == f"lerobot:{folder}"
        assert str(folder / "model.safetensors") in record["external"]["files"]
        assert len(record["best"]["returns"]) == 1


def test_lerobot_eval_runs_our_task_and_its_episode_is_ours(lerobot_python, tmp_path):
    """`lerobot-eval --env.type=bimanual` (the plugin in plugins/lerobot_env_bimanual) runs the
    task; its episode from seed S has the return and success of the same policy stepping the
    benchmark's own env from reset(seed=S), to the last bit that float sums keep."""
    import json

    cfg = load_env_config("zero_noise")
    build_dataset(cfg, "train", 2, tmp_path / "ds", tmp_path / "orig", workers=1, progress=False)
    export_main(["env=zero_noise", f"root={tmp_path / 'ds'}", f"originals={tmp_path / 'orig'}",
                 "format=lerobot", f"out={tmp_path / 'lerobot'}"])
    got = lerobot_train(lerobot_python, tmp_path / "lerobot",
                        ["--policy.type=act", "--policy.dim_model=32", "--policy.n_heads=2",
                         "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1",
                         "--policy.n_vae_encoder_layers=1", "--policy.chunk_size=8",
                         "--policy.n_action_steps=4"], tmp_path / "act", tmp_path)
    assert got.returncode == 0, got.stdout[-2000:] + got.stderr[-4000:]
    folder = tmp_path / "act" / "checkpoints" / "last" / "pretrained_model"
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_HOME=str(tmp_path / "hf"), PYTHONWARNINGS="ignore")
    # state-only envs need --eval.recording=true: LeRobot 0.7.1's videos need an RGB observation
    ev = subprocess.run([str(lerobot_python.parent / "lerobot-eval"), "--env.type=bimanual",
                         f"--policy.path={folder}", "--policy.device=cpu", "--eval.n_episodes=1",
                         "--eval.batch_size=1", "--eval.recording=true", "--seed=1000",
                         f"--output_dir={tmp_path / 'eval'}"], cwd=ROOT, env=env,
                        capture_output=True, text=True, timeout=900)
    assert ev.returncode == 0, ev.stdout[-2000:] + ev.stderr[-4000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    episode = info["per_task"][0]["metrics"]["per_episode"][0]
    mine = run(lerobot_python, "episode_return.py", folder, episode["seed"], tmp=tmp_path)
    assert mine.returncode == 0, mine.stdout + mine.stderr[-4000:]
    ours = json.loads(mine.stdout.strip().splitlines()[-1])
    assert ours["success"] == episode["success"]
    assert np.isclose(ours["sum_reward"], episode["sum_reward"], rtol=1e-5, atol=1e-3), (ours, episode)
