"""A command line's algorithm settings are checked without torch: `algorithms.config` composes
and validates every algorithm's config, and rejects a bad one, with no torch (nor TorchRL,
MuJoCo) imported."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
import sys
from algorithms.config import (AlgoConfigError, algo_config, learns_from_demos,
                               registered_names, typed_config)
names = registered_names()
assert names == ["act", "bc", "dagger", "diffusion", "gail", "ibc"], names
for name in names:
    cfg = algo_config(name, "cpu")
    assert cfg.name == name and type(typed_config(vars(cfg))) is type(cfg), name
assert [n for n in names if not learns_from_demos(n)] == ["dagger"]
try:
    algo_config("bc", "cpu", lr=-1)
except AlgoConfigError as err:
    assert "algo.lr=-1" in str(err), err
else:
    raise AssertionError("bc lr=-1 was accepted")
try:
    typed_config({"name": "nope"})
except AlgoConfigError as err:
    assert "unknown algorithm 'nope'; available: act, bc, dagger, diffusion, gail, ibc" in str(err), err
else:
    raise AssertionError("an unknown algorithm was accepted")
heavy = sorted(m for m in ("torch", "torchrl", "tensordict", "mujoco", "dm_control") if m in sys.modules)
assert not heavy, heavy
print("ok")
"""


def test_configs_validate_without_torch():
    out = subprocess.run([sys.executable, "-c", CHECK], cwd=ROOT, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stdout + out.stderr
