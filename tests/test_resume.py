"""Resuming train.py: after a kill, only with its own settings, checkpoints between evaluations."""
import json
import signal
import time

import pytest

from helpers import train


@pytest.mark.slow
def test_resume_after_kill_matches_uninterrupted_run(data, tmp_path):
    args = ["algo=bc", "algo.iterations=1600", "eval.num_evals=4"]
    full = train(args + [f"hydra.run.dir={tmp_path}/full"], data)
    assert full.returncode == 0, full.stdout + full.stderr
    ref = json.loads((tmp_path / "full" / "results.json").read_text())
    run_dir = tmp_path / "killed"
    proc = train(args + [f"hydra.run.dir={run_dir}"], data, wait=False)
    deadline = time.time() + 240
    while not (run_dir / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (run_dir / "checkpoint.pt").exists() and not (run_dir / "results.json").exists(), \
        "the run finished before it could be killed"
    resumed = train(args + [f"hydra.run.dir={run_dir}"], data)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "resuming" in resumed.stdout + resumed.stderr
    got = json.loads((run_dir / "results.json").read_text())
    strip = lambda r: [(e["step"], e["return_mean"], e["success_rate"], e["env_steps"])  # noqa: E731
                       for e in r["evaluations"]]
    assert strip(got) == strip(ref)


@pytest.mark.slow
def test_a_checkpoint_is_resumed_only_by_its_own_settings(warm, tmp_path):
    args = ["algo=bc", f"hydra.run.dir={tmp_path}/run"]
    assert train(args, warm).returncode == 0
    (tmp_path / "run" / "results.json").unlink()  # as if killed after the last checkpoint
    ckpt = (tmp_path / "run" / "checkpoint.pt").read_bytes()
    other = train(args + ["algo.lr=1e-3"], warm)
    assert other.returncode != 0 and "differs in: algo" in other.stderr
    assert (tmp_path / "run" / "checkpoint.pt").read_bytes() == ckpt  # untouched
    assert train(args, warm).returncode == 0  # its own settings resume it


def test_runs_saved_before_a_setting_existed_still_match(tmp_path):
    """A run written before eval.workers / DAgger's algo.workers existed matches a config that
    has them at the value that behaves as it did; any other value is a difference."""
    from omegaconf import OmegaConf

    from algorithms.common.run_settings import ConfigError, check_resumable

    common = {"env": {"name": "zero_noise"}, "data": {"root": "data/datasets"}}
    now = {"seed": 0, "eval": {"rollouts": 2, "horizon": 9, "workers": 1},
           "algo": {"name": "dagger", "workers": 1}, **common}
    now["data"] = {**common["data"], "max_attempts": None}
    saved = {"seed": 0, "eval": {"rollouts": 2, "horizon": 9}, "algo": {"name": "dagger"}, **common}
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(saved)))
    check_resumable(tmp_path, OmegaConf.create(now))  # no error
    now["eval"]["workers"] = 2
    with pytest.raises(ConfigError, match="differs in: eval"):
        check_resumable(tmp_path, OmegaConf.create(now))


def test_runs_saved_before_the_hole_shape_existed_resume_with_the_box_ring(tmp_path):
    """env.scene.hole_adapter.hole_shape came after runs were on disk (nested three deep):
    their saved scene is the box ring, so they resume at box_ring and at nothing else."""
    from omegaconf import OmegaConf

    from algorithms.common.run_settings import ConfigError, check_resumable

    def config(**hole):
        return {"seed": 0, "eval": {"horizon": 9, "workers": 1}, "algo": {"name": "bc"},
                "data": {"root": "data/datasets", "max_attempts": None},
                "env": {"name": "zero_noise",
                        "scene": {"hole_adapter": {"hole_radius": 0.0055, **hole}}}}

    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(config())))
    check_resumable(tmp_path, OmegaConf.create(config(hole_shape="box_ring")))  # no error
    with pytest.raises(ConfigError, match="differs in: env"):
        check_resumable(tmp_path, OmegaConf.create(config(hole_shape="prisms")))


def test_a_gail_run_saved_before_the_value_fits_subsample_reads_as_the_whole_batch(tmp_path):
    """GAIL's vf_fvp_fraction came after GAIL runs were recorded: their saved settings build
    the whole-batch value fit they trained with, and resume only with that value."""
    from omegaconf import OmegaConf

    from algorithms.common.run_settings import ConfigError, check_resumable
    from algorithms.config import algo_config, typed_config

    now = algo_config("gail")
    assert now.vf_fvp_fraction == 0.1  # the default: the reference's share
    saved = {k: v for k, v in OmegaConf.to_container(OmegaConf.structured(now)).items()
             if k != "vf_fvp_fraction"}
    assert typed_config(saved).vf_fvp_fraction == 1.0
    common = {"seed": 0, "env": {"name": "zero_noise"}, "eval": {"horizon": 9, "workers": 1},
              "data": {"root": "data/datasets", "max_attempts": None}}
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create({**common, "algo": saved})))
    check_resumable(tmp_path, OmegaConf.create({**common, "algo": {**saved, "vf_fvp_fraction": 1.0}}))
    with pytest.raises(ConfigError, match="differs in: algo"):
        check_resumable(tmp_path, OmegaConf.create({**common, "algo": {**saved, "vf_fvp_fraction": 0.1}}))


@pytest.mark.slow
def test_checkpoints_between_evaluations_and_a_stop_change_nothing(data, tmp_path):
    """checkpoint_every adds checkpoints inside an evaluation interval, stop_after_evals ends a
    run early: a run killed between evaluations, resumed, stopped after its first evaluation and
    continued ends exactly as one uninterrupted run."""
    args = ["algo=bc", "algo.iterations=1600", "eval.num_evals=2"]
    full = train(args + [f"hydra.run.dir={tmp_path}/full"], data)
    assert full.returncode == 0, full.stderr
    ref = json.loads((tmp_path / "full" / "results.json").read_text())
    run_dir = tmp_path / "pieces"
    proc = train(args + [f"hydra.run.dir={run_dir}", "checkpoint_every=100"], data, wait=False)
    deadline = time.time() + 240
    while not (run_dir / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    from algorithms.common import checkpoint
    state = checkpoint.load(run_dir / "checkpoint.pt")
    assert state["evaluations"] == [] and 0 < state["algo"]["step"] < 800, \
        "the kill came after the first evaluation"
    stopped = train(args + [f"hydra.run.dir={run_dir}", "checkpoint_every=100",
                            "stop_after_evals=1"], data)
    assert stopped.returncode == 0, stopped.stderr
    said = stopped.stdout + stopped.stderr
    assert "resuming" in said and "stopped after 1 of 2 evaluations" in said
    assert not (run_dir / "results.json").exists()
    rest = train(args + [f"hydra.run.dir={run_dir}"], data)
    assert rest.returncode == 0, rest.stderr
    got = json.loads((run_dir / "results.json").read_text())
    strip = lambda r: [(e["step"], e["return_mean"], e["return_se"], e["other_mode"]["returns"])  # noqa: E731
                       for e in r["evaluations"]]
    assert strip(got) == strip(ref)


@pytest.mark.slow
def test_gail_checkpointing_every_iteration_trains_the_same(data, tmp_path):
    args = ["algo=gail", "algo.iterations=4", "eval.num_evals=2"]
    runs = {}
    for name, extra in (("plain", []), ("every", ["checkpoint_every=1"])):
        r = train(args + extra + [f"hydra.run.dir={tmp_path}/{name}"], data)
        assert r.returncode == 0, r.stderr
        runs[name] = json.loads((tmp_path / name / "results.json").read_text())
    for key in ("evaluations", "collection"):
        a, b = runs["plain"][key], runs["every"][key]
        if key == "evaluations":
            a, b = ([{k: v for k, v in e.items() if "wall" not in k} for e in x] for x in (a, b))
            for e in a + b:  # what a clock measured differs; what was computed may not
                e["training"] = {k: v for k, v in e["training"].items() if "per_s" not in k}
                e["other_mode"] = {k: v for k, v in e["other_mode"].items() if k != "wall_s"}
        assert a == b
