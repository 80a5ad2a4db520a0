"""Typed configuration: YAML and schema agree; bad values name their key."""
import pytest
from omegaconf import OmegaConf

from bimanual.config import CONF_DIR, EnvConfig, env_levels, load_env_config


def _keys(d, prefix=""):
    out = set()
    for k, v in d.items():
        out.add(prefix + k)
        if isinstance(v, dict):
            out |= _keys(v, prefix + k + ".")
    return out


def test_levels():
    assert env_levels() == ["high_noise", "low_noise", "zero_noise"]


def _leaves(keys):
    return {k for k in keys if not any(o.startswith(k + ".") for o in keys)}


def test_simulation_yaml_and_each_scene_variant_cover_the_whole_schema():
    """Every value shared by the variants is in simulation.yaml, every other one in each
    variant's file, and nothing is in both (one home per setting)."""
    base = _leaves(_keys(OmegaConf.to_container(OmegaConf.load(CONF_DIR / "simulation.yaml"))))
    schema = OmegaConf.to_container(OmegaConf.structured(EnvConfig))
    for k in ("noise", "name"):
        schema.pop(k)
    variants = {}
    for path in sorted((CONF_DIR / "scene").glob("*.yaml")):
        assert path.read_text().startswith("# @package env.scene")
        keys = _keys(OmegaConf.to_container(OmegaConf.load(path)), "scene.")
        variants[path.stem] = _leaves(keys)
    assert set(variants) == {"reference", "realistic"}
    assert variants["reference"] == variants["realistic"]  # the same keys, other values
    assert not base & variants["reference"]
    assert base | variants["reference"] == _leaves(_keys(schema))


def test_levels_differ_only_in_noise():
    z, h = load_env_config("zero_noise"), load_env_config("high_noise")
    assert z.scene == h.scene and z.controller == h.controller and z.task == h.task
    assert h.noise.action.rpy_deg == 6.5 and h.noise.observation.scale == [0.9, 1.1]
    assert z.noise.action.bias == 0.0


@pytest.mark.parametrize("override,key", [
    (["controller.kp=fast"], "controller.kp"),
    (["controller.nope=1"], "controller.nope"),
    (["task.ewma_alpha=0"], "task.ewma_alpha"),
    (["noise.action.scale=[1.2,0.8]"], "noise.action.scale"),
])
def test_bad_values_name_the_key(override, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        load_env_config("zero_noise", override)


@pytest.mark.slow
def test_an_unknown_algorithm_lists_every_registered_one_in_a_fresh_process():
    import subprocess
    import sys

    code = ("from algorithms.common.base import algorithm_class\n"
            "try:\n    algorithm_class('nope')\nexcept ValueError as e:\n    print(e)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "unknown algorithm 'nope'; available: act, bc, dagger, diffusion, gail, ibc" in out.stdout, \
        out.stdout + out.stderr


def test_config_files_carry_no_yaml_anchors():
    """Anchors (`&id001` / `*id001`, left by a dump) hide a value's home: each is spelled out."""
    import re

    conf = CONF_DIR.parent
    found = [f"{p.relative_to(conf)}: {ln.strip()}" for p in conf.rglob("*.yaml")
             for ln in p.read_text().splitlines() if re.search(r"(^|\s)[&*][A-Za-z_]\w*", ln.split("#")[0])]
    assert found == []


@pytest.mark.parametrize("label,ok", [
    ("smoke", True), ("lr=1e-4,b+2", True), ("a" * 64, True),
    ("x/../../..", False), ("../up", False), ("/abs/path", False), ("a..b", False),
    ("a" * 65, False), ("", False), ("sp ace", False), (".hidden", False),
])
def test_labels_that_name_files_are_never_paths(label, ok):
    from algorithms.common.run_settings import ConfigError, check_label

    if ok:
        check_label("run_tag", label)
    else:
        with pytest.raises(ConfigError, match=r"run_tag=.* is not a label"):
            check_label("run_tag", label)
