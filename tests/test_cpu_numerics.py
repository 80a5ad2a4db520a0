"""Pinned CPU numerics: the variables, the read-back, and a pin that did not take effect."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from bimanual import cpu_numerics
from helpers import ROOT

STATE = "import json, bimanual; from bimanual import cpu_numerics as c; print(json.dumps(c.state()))"


def child(code: str, **env) -> subprocess.CompletedProcess:
    base = cpu_numerics.without_pin(os.environ)
    base.pop(cpu_numerics.MODE_VARIABLE, None)
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          env={**base, **env}, timeout=120)


def avx512() -> bool:
    out = child("import json; from numpy._core._multiarray_umath import __cpu_features__ as f; "
                "print(json.dumps(f.get('X86_V4', False)))",
                **{cpu_numerics.MODE_VARIABLE: "native"})
    return json.loads(out.stdout)


def test_this_process_is_pinned():
    st = cpu_numerics.state()
    assert st["pinned"] and st["problems"] == [] and st["numpy"]["active"] == ["X86_V3"]
    assert st["torch"]["capability"] == "AVX2"  # the tests imported torch after bimanual
    assert all(os.environ[k] == v for k, v in cpu_numerics.FIXED.items())


def test_a_fresh_process_pins_itself_and_keeps_outside_settings():
    st = json.loads(child(STATE, NPY_DISABLE_CPU_FEATURES="AVX512_SPR").stdout)
    assert st["pinned"] and st["numpy"]["active"] == ["X86_V3"]
    assert st["environment"]["NPY_DISABLE_CPU_FEATURES"] == "AVX512_SPR X86_V4 AVX512_ICL"


def test_native_mode_is_recorded_as_unpinned():
    st = json.loads(child(STATE, **{cpu_numerics.MODE_VARIABLE: "native"}).stdout)
    assert st["mode"] == "native" and st["pinned"] is False and st["problems"] == []
    assert "NPY_DISABLE_CPU_FEATURES" not in st["environment"]


def test_numpy_imported_first_is_said_in_one_line_and_recorded():
    if not avx512():
        pytest.skip("this CPU has no AVX-512: numpy imported first runs the pinned kernels anyway")
    code = ("import numpy; import bimanual; from bimanual import make_env, cpu_numerics as c\n"
            "import json; print(json.dumps(c.state()))\n"
            "make_env('zero_noise', num_envs=1, horizon=2, overrides=['num_start_states=1'],"
            " progress=False)\n")
    out = child(code)
    assert out.returncode == 0, out.stderr
    st = json.loads(out.stdout.strip().splitlines()[0])
    assert st["pinned"] is False and "imported before bimanual" in st["problems"][0]
    warnings = [ln for ln in out.stderr.splitlines() if "numerics" in ln and "not pinned" in ln]
    assert len(warnings) == 1, out.stderr
