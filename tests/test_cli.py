"""The command line a newcomer meets: short help with only real choices, one-line errors (exit
status 2) that suggest the closest key or option, and no run folder left by a bad setting."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bimanual import cli
from bimanual.config import CONF_DIR, CONF_ROOT

ROOT = Path(__file__).resolve().parents[1]
ENV = {"WANDB_MODE": "disabled", "MUJOCO_GL": "egl", "PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin"}


def run(*argv, timeout=300):
    return subprocess.run([sys.executable, *argv], cwd=ROOT, env=ENV, capture_output=True,
                          text=True, timeout=timeout)


def train_help() -> str:
    import train

    return cli.help_text("python train.py", train.__doc__, CONF_DIR, "config", groups=True)


def test_train_help_is_short_and_shows_only_train_choices():
    text = train_help()
    lines = text.splitlines()
    assert len(lines) < 60
    assert lines[0].startswith("usage: python train.py")
    examples = [ln for ln in lines if ln.strip().startswith("python train.py")]
    assert len(examples) >= 6
    block = text.split("choices")[1].split("settings")[0].splitlines()[1:]
    groups = [ln.split()[0] for ln in block if ln.startswith("  ") and ln[2] != " "]  # not a wrapped note
    assert all(len(ln) <= 100 for ln in lines)
    assert not any(ln.rstrip().endswith("...") for ln in lines)  # wrapped, never cut off
    assert re.search(r"^ {62} a preset of the paper's protocol$", text, re.M)  # its own line, in the column
    assert groups == ["algo", "budget", "env", "experiment", "hparams_search", "hydra/launcher", "logger", "scene",
                      "tuned"]
    assert re.search(r"^  env +high_noise\|low_noise\|zero_noise\* ", text, re.M)  # no `base`
    for other in ("evaluate", "video", "report", "dashboard", "export", "sensitivity", "budget/cpu"):
        assert not re.search(rf"^  {other}\b", text, re.M), other


def test_other_entry_points_configs_are_outside_train_search_path():
    assert sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir()) == [
        "algo", "budget", "env", "experiment", "hparams_search", "hydra", "logger", "scene", "tuned"]
    for tool in ("evaluate", "video", "report", "dashboard", "export", "hp_analysis", "demos"):
        assert (CONF_ROOT / tool / "config.yaml").exists(), tool
    assert sorted(p.stem for p in (CONF_ROOT / "sensitivity").glob("*.yaml")) == [
        "act", "bc", "dagger", "diffusion", "gail", "ibc"]


@pytest.mark.parametrize("override, message", [
    ("algo.lrr=1", "algo.lrr is not a setting (did you mean algo.lr?)"),
    ("alog=bc", "alog is not a setting (did you mean algo?)"),
    ("algo=bcc", "algo=bcc is not an option (did you mean algo=bc?); valid: act, bc, dagger"),
    ("env=base", "env=base is not an option; valid: high_noise, low_noise, zero_noise"),
    ("eval.rollout=3", "did you mean eval.rollouts?"),
    ("demos=0", "demos=0 must be >= 1"),
    ("seed=x", "seed='x' must be an integer"),
    ("data.max_attempts=199", "data.max_attempts=199 must be an integer >= the 200 episodes"),
])
def test_a_bad_setting_is_one_line_with_the_closest_key(override, message, capsys):
    import train

    with pytest.raises(cli.UsageError) as err:
        cli.precheck(CONF_DIR, "config", [override], train.check_composed)
    assert err.value.code == 2
    assert message in str(err.value)
    assert capsys.readouterr().err.count("\n") == 1


def test_the_algorithm_keys_suggested_follow_algo():
    with pytest.raises(cli.UsageError, match=r"did you mean algo.kl_weight\?"):
        cli.precheck(CONF_DIR, "config", ["algo=act", "algo.kl_weigth=1"], None)


def test_settings_and_required_keys_come_from_the_config_file():
    keys = {k: (v, doc) for k, v, doc in cli.settings(CONF_ROOT / "evaluate" / "config.yaml")}
    assert keys["run"][0] == "null" and "run directory" in keys["run"][1]  # or policy=
    assert keys["policy"][0] == "null" and "module:factory" in keys["policy"][1]
    assert cli.required_keys(CONF_ROOT / "video" / "config.yaml") == {
        "run": keys_doc(CONF_ROOT / "video" / "config.yaml", "run")}
    assert keys["eval.starts"][0] == "null"
    assert cli.required_keys(CONF_ROOT / "hp_analysis" / "config.yaml") == {
        "study": keys_doc(CONF_ROOT / "hp_analysis" / "config.yaml", "study")}


def keys_doc(path: Path, key: str) -> str:
    return {k: doc for k, _, doc in cli.settings(path)}[key]


def test_hydra_flags_and_their_values_are_not_overrides():
    flags, overrides = cli.split_argv(["--cfg", "job", "algo=act", "-p", "algo", "--multirun", "seed=1"])
    assert flags == ["--cfg", "-p", "--multirun"] and overrides == ["algo=act", "seed=1"]


# ------------------------------------------------------------------------- whole commands
ENTRY_POINTS = {  # command -> (a mandatory value it lacks alone, or None)
    ("train.py",): None,
    ("evaluate.py",): "run=",
    ("video.py",): "run=",
    ("-m", "sweeps.report"): None,
    ("-m", "sweeps.dashboard"): None,
    ("-m", "sweeps.hp_analysis"): "study=",
    ("-m", "sweeps.records"): "runs",
    ("-m", "sweeps.failures"): "run",
    ("-m", "bimanual.demos"): None,
    ("-m", "bimanual.export"): "out=",
}


@pytest.mark.slow
@pytest.mark.parametrize("command", list(ENTRY_POINTS), ids=" ".join)
def test_every_entry_point_answers_help_and_names_a_missing_value(command):
    shown = run(*command, "--help")
    assert shown.returncode == 0 and shown.stdout.startswith("usage:"), shown.stderr
    assert "Traceback" not in shown.stderr and "GLFW" not in shown.stderr, shown.stderr
    missing = ENTRY_POINTS[command]
    if missing is None:
        return
    bare = run(*command)
    assert bare.returncode == 2
    assert bare.stderr.strip().count("\n") == 0 and missing in bare.stderr, bare.stderr


# what each entry point does before its settings are known to work: its help, and one bad
# setting, in a fresh process (the libraries a previous test loaded would hide an import)
LIGHT_PATHS = {
    "train": "cli.help_text('python train.py', train.__doc__, CONF_DIR, 'config', groups=True)\n"
             "try:\n    cli.precheck(CONF_DIR, 'config', ['algo.lr=-1'], train.check_composed)\n"
             "except cli.UsageError as err:\n    print(err)",
    "evaluate": "from omegaconf import OmegaConf\n"
                "cfg = OmegaConf.load(CONF_ROOT / 'evaluate' / 'config.yaml')\n"
                "cfg.run = 'no_such_run'\n"
                "try:\n    evaluate.evaluate(cfg)\nexcept ValueError as err:\n    print(err)",
    "video": "from omegaconf import OmegaConf\n"
             "cfg = OmegaConf.load(CONF_ROOT / 'video' / 'config.yaml')\n"
             "cfg.run = 'no_such_run'\n"
             "try:\n    video.record_run(cfg)\nexcept ValueError as err:\n    print(err)",
}


@pytest.mark.parametrize("entry", list(LIGHT_PATHS))
def test_help_and_a_bad_setting_load_neither_torch_nor_mujoco(entry):
    code = (f"import sys\nimport {entry}\nfrom bimanual import cli\n"
            f"from bimanual.config import CONF_DIR, CONF_ROOT\n{LIGHT_PATHS[entry]}\n"
            f"print(sorted(m for m in ('torch', 'torchrl', 'mujoco', 'dm_control') if m in sys.modules))")
    r = run("-c", code)
    assert r.returncode == 0, r.stderr
    said, loaded = r.stdout.strip().splitlines()[-2:]
    assert ("algo.lr=-1" if entry == "train" else "no_such_run: no such directory") in said, said
    assert loaded == "[]", loaded


@pytest.mark.slow
def test_a_config_error_leaves_no_run_folder(tmp_path):
    before = run("train.py", f"hydra.run.dir={tmp_path / 'early'}", "demos=0")
    assert before.returncode == 2 and "demos=0" in before.stderr
    # found only once the run has started (Hydra has made the folder): no dataset to train on
    during = run("train.py", f"hydra.run.dir={tmp_path / 'late'}", "experiment=smoke",
                 f"data.root={tmp_path / 'none'}", "data.generate_if_missing=false")
    assert during.returncode == 2 and "no dataset" in during.stderr, during.stderr
    assert during.stderr.strip().count("\n") == 0
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_cfg_job_shows_the_budget():
    shown = run("train.py", "algo=act", "budget=cpu", "--cfg", "job")
    assert shown.returncode == 0, shown.stderr
    assert re.search(r"^budget: cpu$", shown.stdout, re.M)
    assert re.search(r"^  max_batches_per_epoch: 100$", shown.stdout, re.M)


def test_a_path_holding_equals_is_quoted_for_hydra_and_other_arguments_are_kept():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    path = "outputs/runs/bc/zero_noise/paper/demos200_seed0_scene=realistic/it's\\"
    quoted = cli.quote_value(f"run={path}")
    (parsed,) = OverridesParser.create().parse_overrides([quoted])
    assert parsed.value() == path
    for kept in ("algo=bc", "--multirun", "run='a=b'", "+x=1", "seed=0,1"):
        assert cli.quote_value(kept) == kept
