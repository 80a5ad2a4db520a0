"""sweeps.failures on hand-made rollouts: phases from the pin-hole features, the closest
approach, and the steps outside the demos' range."""
import json

import numpy as np
import pytest

from sweeps import failures


def _obs(xy_mm: float, z_mm: float, force: float = 5.0, steps: int = 4) -> np.ndarray:
    o = np.zeros((steps, 36))
    for arm in (0, 18):  # the features hold cbrt(pin - hole) in metres
        o[:, arm + 9] = np.cbrt(xy_mm / 1000.0)
        o[:, arm + 11] = np.cbrt(z_mm / 1000.0)
        o[:, arm + 12] = force
    return o


def _velocities(*per_step: float) -> np.ndarray:
    """Actions (T, 18) whose commanded velocities (both arms, every axis) are `per_step`."""
    a = np.zeros((len(per_step), 18))
    a[:, [6, 7, 8, 15, 16, 17]] = np.asarray(per_step)[:, None]
    return a


def test_phases_offsets_and_what_lies_outside_the_demos():
    expert = {"observation": np.concatenate([_obs(x, 10.0) for x in (0.5, 5.0, 50.0)]),
              "action": np.concatenate([_velocities(0.0, 0.1, 0.2, 0.3)] * 3),
              "episode": np.repeat(np.arange(3), 4)}  # 0.1 m/s per step, not across episodes
    rollouts = [_obs(0.1, 0.2), _obs(1.0, 10.0, force=30.0), _obs(10.0, 30.0), _obs(100.0, 40.0)]
    obs = np.concatenate(rollouts)
    actions = np.concatenate([_velocities(0.0, 0.1, 0.2, 0.3)] * 3 + [_velocities(1, -1, 1, -1)])
    rollout = np.repeat(np.arange(4), 4)
    bands = failures.Bands(aligned_mm=2.0, near_mm=20.0)
    rec = failures.analyse(obs, actions, rollout, [True, False, False, False], expert, bands)
    assert rec["demos_action_change"] == 0.1
    assert rec["rollouts"][0]["action_change"] == 0.1
    assert rec["rollouts"][3]["action_change"] == 2.0  # jumping between +-1 m/s every step
    assert rec["phases"] == {"seated": 1, "aligned": 1, "near": 1, "far": 1}
    r = {x["rollout"]: x for x in rec["rollouts"]}
    assert r[1]["end_offset_mm"] == [[1.0, 10.0], [1.0, 10.0]]
    assert r[2]["closest_xy_mm"] == 10.0
    assert r[1]["outside_demos"] == 1.0 and r[1]["most_outside"] == "force"  # 30 N: never in the demos
    assert r[3]["outside_demos"] == 1.0  # 100 mm: beyond the demos' 50
    assert r[0]["success"] and not r[3]["success"]
    # the bands come from the caller (a run's success test), not from the module
    wide = failures.analyse(obs, actions, rollout, [True, False, False, False], expert,
                            failures.Bands(aligned_mm=20.0, near_mm=200.0))
    assert wide["phases"] == {"seated": 1, "aligned": 2, "near": 1, "far": 0}
    assert wide["bands_mm"] == {"aligned_mm": 20.0, "near_mm": 200.0}
    # a wider tail narrows the demos' range: 4 mm lies inside the demos' 0.5-50 mm when only
    # their extreme 0.1 % is left out, outside once 40 % is (the range shrinks to their 5 mm)
    one = dict(actions=_velocities(0.0, 0.1, 0.2, 0.3), rollout=np.zeros(4, int),
               successes=[False], expert=expert, bands=bands)
    assert failures.analyse(_obs(4.0, 10.0), **one)["rollouts"][0]["outside_demos"] == 0.0
    cut = failures.analyse(_obs(4.0, 10.0), **one, tail_pct=40.0)["rollouts"][0]
    assert cut["outside_demos"] == 1.0 and cut["most_outside"] == "pin_hole"
    with pytest.raises(ValueError, match="tail_pct"):
        failures.analyse(obs, actions, rollout, [True] * 4, expert, bands, tail_pct=50.0)


@pytest.mark.slow
def test_any_evaluation_of_a_run_that_kept_them_all(smoke_data, tmp_path, capsys):
    """eval.save_all_rollouts=true keeps every evaluation's rollouts; sweeps.failures --eval k
    reads one (a swing between evaluations can be looked into after the run)."""
    from helpers import copy_smoke_data, train

    run = tmp_path / "run"
    got = train([f"hydra.run.dir={run}", "eval.save_all_rollouts=true"],
                copy_smoke_data(smoke_data, tmp_path / "data"))
    assert got.returncode == 0, got.stderr
    assert sorted(p.name for p in (run / "rollouts").iterdir()) == ["eval0.npz", "eval1.npz"]
    best = json.loads((run / "results.json").read_text())["best"]["eval_index"]
    with (np.load(run / "rollouts" / f"eval{best}.npz") as z,
          np.load(run / "best_rollouts.npz") as b,
          np.load(run / "rollouts" / f"eval{1 - best}.npz") as other):
        assert len(z["successes"]) == 2 and z["observation"].shape[1] == 36
        assert int(b["step"]) == int(z["step"])  # the best evaluation's file holds its rollouts
        assert np.array_equal(z["observation"], b["observation"])
        assert not np.array_equal(other["observation"], z["observation"])
    failures.main([str(run), "--eval", "1", "--out", str(tmp_path / "f.json")])
    out = capsys.readouterr().out
    assert "evaluation 1 at step 200" in out and "action change" in out
    rec = json.loads((tmp_path / "f.json").read_text())  # the bands of the run's success test
    assert rec["bands_mm"] == {"aligned_mm": 2.0, "near_mm": 20.0} and rec["tail_pct"] == 0.1
    with pytest.raises(SystemExit) as e:
        failures.main([str(run), "--eval", "1", "--tail", "60"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        failures.main([str(run), "--eval", "7"])
    assert e.value.code == 2
