"""A policy folder (`model.safetensors` + `config.json`): the policy acts as it did, and what
is not a policy of this project is refused with one line."""
from __future__ import annotations

import json

import pytest
import torch
from tensordict import TensorDict

from algorithms.common import policy_file
from algorithms.common.checkpoint import CheckpointError
from algorithms.common.restore import compare
from bimanual.starts import Starts
from algorithms.config import algo_config
from bimanual.task import ACT_DIM, OBS_DIM


def actions(algo, obs):
    policy = algo.acting_policy()
    policy.reset(len(obs), list(range(len(obs))))
    return policy(TensorDict({"observation": obs}, batch_size=[len(obs)]))["action"]


@pytest.mark.parametrize("name", ["bc", "dagger", "gail", "ibc", "act", "diffusion"])
def test_a_policy_acts_the_same_after_its_folder_is_read_back(name, tmp_path):
    """Built on random data of the task's sizes (its normalisers fitted to it), written, read
    back into an algorithm built on other data: the statistics come from the file."""
    cfg = algo_config(name, "smoke")
    torch.manual_seed(1)
    algo = policy_file.build_acting(cfg, OBS_DIM, ACT_DIM, torch.device("cpu"))
    for module in algo.acting_modules().values():  # every tensor away from its initial value
        for t in module.state_dict().values():
            if t.is_floating_point():
                t.add_(torch.rand(t.shape) * 0.01)
    policy_file.save_policy(tmp_path / "policy", algo, {"returns": [1.0]}, [])
    back, config = policy_file.load_policy(tmp_path / "policy", torch.device("cpu"))
    assert config["algorithm"] == name and config["evaluation"] == {"returns": [1.0]}
    obs = torch.randn(3, OBS_DIM)
    assert torch.equal(actions(algo, obs), actions(back, obs))


def test_what_is_not_a_policy_folder_is_refused_in_one_line(tmp_path):
    algo = policy_file.build_acting(algo_config("bc", "smoke"), OBS_DIM, ACT_DIM, torch.device("cpu"))
    folder = tmp_path / "policy"
    policy_file.save_policy(folder, algo, {}, [])
    config = json.loads((folder / "config.json").read_text())
    weights = (folder / "model.safetensors").read_bytes()
    cases = {
        "not a bimanual-policy config": lambda: (folder / "config.json").write_text('{"format": "x"}'),
        "cannot be read": lambda: (folder / "config.json").write_text("{not json"),
        "sha256 differs": lambda: (folder / "model.safetensors").write_bytes(
            weights[:len(weights) // 2] + bytes([weights[len(weights) // 2] ^ 0xFF])
            + weights[len(weights) // 2 + 1:]),
        "does not fit": lambda: (folder / "config.json").write_text(json.dumps(
            {**config, "algo": {**config["algo"], "hidden": [8]}})),
    }
    for message, damage in cases.items():
        policy_file.save_policy(folder, algo, {}, [])
        damage()
        with pytest.raises(CheckpointError, match=message):
            policy_file.load_policy(folder, torch.device("cpu"))


def test_the_verdict_names_the_cause_of_a_difference():
    stored = {"returns": [1.0, 2.0, 3.0], "lengths": [5, 5, 5], "code": None}
    again = {"returns": [1.0, 2.0, 3.000001], "lengths": [5, 5, 5]}
    other_starts = Starts([], "the local data", [2], True)
    out = compare(again, stored, 3, other_starts, {}, {})
    assert out["differing_rollouts"] == [2] and out["reproduces_stored"] is False
    assert out["verdict"].startswith("bit-identical: 2 of 3, the rest within 1e-06; the starts of "
                                     "rollouts [2] are not the run's")
    unchecked = compare(again, stored, 3, Starts([], "the local data (x), of another identity "
                                                     "than the run's", [], False), {}, {})
    assert "no checksums of its evaluation starts" in unchecked["verdict"]
    assert "another identity" in unchecked["verdict"]
    same = compare(stored, stored, 2, Starts([], "s", [], True), {}, {})
    assert same["reproduces_stored"] and same["verdict"].startswith("bit-identical: all 2")
