"""Any policy under the benchmark's protocol (`bimanual.benchmark`, `evaluate.py policy=`):
the same rollouts as a training run's evaluation, and the page's example run as written."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from bimanual import benchmark
from helpers import ROOT, copy_smoke_data, train

PAGE = ROOT / "docs" / "evaluate-your-own-policy.md"


class Wrapped:
    """One of this project's trained policies behind the generic interface."""

    def __init__(self, acting):
        self.acting = acting

    def reset(self, n, seeds=None):
        self.acting.reset(n, seeds)

    def act(self, observation):
        td = TensorDict({"observation": torch.as_tensor(observation)}, batch_size=[len(observation)])
        return self.acting(td)["action"].numpy()


@pytest.mark.slow
def test_a_policy_behind_the_interface_gives_the_training_runs_rollouts(smoke_data, tmp_path):
    """The smoke BC run's best policy, wrapped as a reset/act object and scored by
    `benchmark.evaluate` with the run's seed and evaluation: its stored rollouts, bit for bit."""
    from algorithms.common.restore import restore_policy

    data = copy_smoke_data(smoke_data, tmp_path / "data")
    r = train(["algo=bc", f"hydra.run.dir={tmp_path}/run"], data)
    assert r.returncode == 0, r.stderr
    algo, run_cfg, _, stored = restore_policy(tmp_path / "run")
    result = benchmark.evaluate(Wrapped(algo.acting_policy()), env="zero_noise", seed=0,
                                eval_index=stored["eval_index"], rollouts=2,
                                horizon=int(run_cfg.eval.horizon), originals=data / "orig",
                                datasets=data / "ds")
    assert result["returns"] == stored["returns"] and result["lengths"] == stored["lengths"]
    assert str(data / "orig") in result["starts"]


def test_a_policy_without_the_interface_or_with_wrong_actions_is_named():
    with pytest.raises(TypeError, match="object has no reset"):
        benchmark.PolicyAdapter(object(), 36, 18)

    class Short:
        def reset(self, n):
            self.n = n

        def act(self, obs):
            return np.zeros((len(obs), 3))

    adapter = benchmark.PolicyAdapter(Short(), 36, 18)
    adapter.reset(2)
    with pytest.raises(ValueError, match=r"returned shape \(2, 3\); the task needs \(2, 18\)"):
        adapter(TensorDict({"observation": torch.zeros(2, 36)}, batch_size=[2]))


@pytest.mark.slow
def test_the_pages_example_runs_as_written_and_lands_in_the_report(tmp_path):
    """The module and the command of docs/evaluate-your-own-policy.md, in a fresh folder with
    no data: a record with the policy's provenance, placed in the report as external."""
    blocks = re.findall(r"```python\n(# my_policies.py\n.*?)```", PAGE.read_text(), re.S)
    assert len(blocks) == 1, "the page's example module"
    (tmp_path / "my_policies.py").write_text(blocks[0])
    command = re.search(r"```bash\n(python evaluate.py policy=[^\n]*)\n```", PAGE.read_text()).group(1)
    args = command.split()[2:] + ["rollouts=2", "budget=smoke", f"out={tmp_path}/runs/hold"]
    env = dict(os.environ, WANDB_MODE="disabled", PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, str(ROOT / "evaluate.py"), *args], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    rec = json.loads((tmp_path / "runs" / "hold" / "results.json").read_text())
    assert rec["algorithm"] == "make_hold_still" and rec["best"]["success_rate"] == 0.0
    assert len(rec["best"]["returns"]) == 2 and rec["horizon"] == 2400
    ext = rec["external"]
    assert ext["policy"] == "my_policies:make_hold_still" and len(ext["module_sha256"]) == 64
    assert ext["description"] == "holds both arms still"
    assert "regenerated" in rec["starts"] and not (tmp_path / "data").exists()
    again = subprocess.run([sys.executable, str(ROOT / "evaluate.py"), *args], cwd=tmp_path,
                           env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "never overwritten" in again.stderr
    report = subprocess.run([sys.executable, "-m", "sweeps.report", f"runs={tmp_path}/runs",
                             f"out={tmp_path}/report"], cwd=ROOT, env=env, capture_output=True,
                            text=True, timeout=600)
    assert report.returncode == 0, report.stderr[-2000:]
    assert "make_hold_still [external]" in (tmp_path / "report" / "report.md").read_text()


def test_evaluate_takes_a_run_or_a_policy(tmp_path):
    env = dict(os.environ, WANDB_MODE="disabled")
    for args, message in (([], "give run=<run dir>"),
                          ([f"run={tmp_path}", "policy=a:b"], "not both"),
                          (["policy=nocolon"], "is not module:factory"),
                          (["policy=no_such_module_here:make"], "No module named")):
        r = subprocess.run([sys.executable, str(ROOT / "evaluate.py"), *args], cwd=tmp_path,
                           env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and message in r.stderr, r.stderr[-1500:]
    assert not list(Path(tmp_path).iterdir())


class CountdownEnv:
    """n simulations; simulation i ends after lengths[i] steps (no physics)."""

    def __init__(self, lengths):
        self.lengths, self.n, self.t = torch.tensor(lengths), len(lengths), 0

    def counters(self):
        return {"invalid_rotations": 0, "singular_steps": 0}

    def reset(self):
        self.t = 0
        return TensorDict({"observation": torch.zeros(self.n, 36)}, [self.n])

    def step(self, td):
        self.t += 1
        flags = torch.zeros(self.n, 1, dtype=torch.bool)
        nxt = TensorDict({"observation": torch.zeros(self.n, 36), "reward": torch.zeros(self.n, 1),
                          "success": flags, "unstable": flags,
                          "done": (self.t >= self.lengths).unsqueeze(1)}, [self.n])
        return td.set("next", nxt)


def test_an_evaluation_measures_the_step_to_step_action_change_of_live_rollouts():
    """Rollout 0 flips its velocities between +1 and -1 (a change of 2 m/s per step) for its 3
    steps; rollout 1 holds them for 5: over the 2 + 4 consecutive pairs, 2 x 2 / 6. What a
    finished rollout's policy output does afterwards counts for nothing; the demos' figure is
    the same measure over a dataset's episodes."""
    from bimanual.task import ACTION_VELOCITY

    class Flipping:
        def reset(self, n, seeds=None):
            self.t = 0

        def __call__(self, td):
            a = torch.zeros(td.batch_size[0], 18)
            a[0, ACTION_VELOCITY] = (-1.0) ** self.t
            a[1, ACTION_VELOCITY] = 0.5
            self.t += 1
            return td.set("action", a)

    res = benchmark.run_evaluation(CountdownEnv([3, 5]), Flipping(), keep_samples=True)
    assert res["action_change"] == pytest.approx(4 / 6)
    samples = res["samples"]
    order = np.lexsort((np.arange(len(samples["rollout"])), samples["rollout"]))
    assert benchmark.action_change(samples["action"][order], samples["rollout"][order]) \
        == pytest.approx(4 / 6)
