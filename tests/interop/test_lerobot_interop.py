"""Checked by LeRobot itself (marked interop: `make test-interop`; not part of `make test`):
LeRobot 0.7.1, in its own Python 3.12 venv, loads our export offline and every value equals
the source dataset's; the committed reference copy is what LeRobot's writer makes today."""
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
