"""Pinned CPU numerics: the same bits from the same seed on every x86-64 CPU with AVX2 + FMA.

Libraries choose their floating-point kernels by CPU when they load: numpy's math functions
(`exp`, `arctan2`, `cbrt`, ...) have AVX-512 variants, torch vectorises for the widest unit it
finds, MKL and oneDNN pick AVX-512 paths on Intel. Two CPUs then differ in the last bit, the
contact dynamics amplify it, and an expert episode ends at another step. `pin()` holds every
such choice to x86-64-v3 (AVX2 + FMA), which every x86-64 CPU of the last decade has, through
the variables each library reads when it loads; it must run before they load, so `import
bimanual` runs it first (and `algorithms` and `sweeps` import `bimanual` first). Child
processes inherit the variables. `state()` reads back what each library chose; `problems()`
says, one line each, where the pin did not take effect (numpy imported first, a CPU without
AVX2), so a process never records pinned numerics it does not have.

OpenBLAS is left alone on purpose: `OPENBLAS_CORETYPE` and `OPENBLAS_L2_SIZE` are set on some
machines because older builds crash or compute wrongly there. The simulation path instead
calls no BLAS or LAPACK at all (`bimanual.linalg`), so OpenBLAS's kernel choice never reaches
a rollout.

`BIMANUAL_NUMERICS=native` (in the environment, because the choice acts before any library
loads) turns the pin off: each library's fastest kernels for this CPU; records then say
`pinned: false`. This module imports nothing heavy: it runs before numpy exists.
"""
from __future__ import annotations

import os
import platform
import sys

MODE_VARIABLE = "BIMANUAL_NUMERICS"
PINNED, NATIVE = "x86-64-v3", "native"
# numpy's runtime-dispatched targets above x86-64-v3 (its baseline is x86-64-v2; it dispatches
# X86_V3, X86_V4, AVX512_ICL, AVX512_SPR). Disabling a target this CPU lacks is a no-op.
NUMPY_TARGET = "X86_V3"
NUMPY_DISABLED = ("X86_V4", "AVX512_ICL", "AVX512_SPR")
# torch's vectorised kernels, MKL's conditional numerical reproducibility, oneDNN's widest ISA
FIXED = {"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": "AVX2", "DNNL_MAX_CPU_ISA": "AVX2",
         "ONEDNN_MAX_CPU_ISA": "AVX2"}
PIN_VARIABLES = ("NPY_DISABLE_CPU_FEATURES", *FIXED)  # what pin() sets
RECORDED = ("NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES", *FIXED,
            "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OMP_NUM_THREADS", MODE_VARIABLE)


def mode() -> str:
    value = os.environ.get(MODE_VARIABLE, PINNED).strip() or PINNED
    if value not in (PINNED, NATIVE):
        print(f"warning: {MODE_VARIABLE}={value!r} is not {PINNED!r} or {NATIVE!r}; "
              f"the numerics stay pinned ({PINNED})", file=sys.stderr)
        return PINNED
    return value


def _is_x86() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


def pin() -> None:
    """Set the variables that pin each library's CPU kernels (before they load)."""
    if mode() == NATIVE or not _is_x86():
        return
    if "NPY_ENABLE_CPU_FEATURES" not in os.environ:  # numpy refuses both at once
        given = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()
        os.environ["NPY_DISABLE_CPU_FEATURES"] = " ".join(dict.fromkeys(
            [*given, *NUMPY_DISABLED]))
    os.environ.update(FIXED)


def without_pin(env: dict) -> dict:
    """`env` without the pin's variables: a child started with it pins (or not) by itself."""
    return {k: v for k, v in env.items() if k not in PIN_VARIABLES}


def with_problems(st: dict, extra: list[str]) -> dict:
    """A state record with more problems (e.g. worker processes'), `pinned` recomputed."""
    found = list(dict.fromkeys(st["problems"] + extra))
    return dict(st, problems=found, pinned=st["mode"] == PINNED and not found)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _numpy_state() -> dict:
    from numpy._core._multiarray_umath import (__cpu_baseline__, __cpu_dispatch__,
                                                __cpu_features__)

    return {"baseline": list(__cpu_baseline__),
            "active": [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]}


def _openblas_core() -> str | None:
    """The kernel set numpy's bundled OpenBLAS chose (not used by the simulation path)."""
    import ctypes
    import glob

    import numpy

    libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__) + ".libs", "*openblas*.so*"))
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
            for name in ("scipy_openblas_get_corename64_", "openblas_get_corename"):
                if hasattr(lib, name):
                    fn = getattr(lib, name)
                    fn.restype = ctypes.c_char_p
                    return fn().decode()
        except OSError:
            continue
    return None


def state() -> dict:
    """What this process computes with: the mode, the CPU, what each loaded library chose and
    the variables behind it (torch only once something has loaded it)."""
    out = {"mode": mode(), "cpu": cpu_model(), "machine": platform.machine(),
           "numpy": _numpy_state(), "openblas_core": _openblas_core(),
           "environment": {k: os.environ[k] for k in RECORDED if k in os.environ}}
    if "torch" in sys.modules:
        import torch

        out["torch"] = {"capability": torch.backends.cpu.get_cpu_capability(),
                        "threads": torch.get_num_threads(),
                        "interop_threads": torch.get_num_interop_threads()}
    out["problems"] = problems(out)
    out["pinned"] = out["mode"] == PINNED and not out["problems"]
    return out


def problems(st: dict | None = None) -> list[str]:
    """Why this process's numerics are not the pinned ones ([] when they are, or when the pin
    is turned off on purpose)."""
    st = st or {"mode": mode(), "numpy": _numpy_state(), "machine": platform.machine()}
    if st["mode"] == NATIVE:
        return []
    if st["machine"].lower() not in ("x86_64", "amd64"):
        return [f"this is a {st['machine']} CPU: the pin covers x86-64 only, so results here "
                f"can differ from the records in their last bits"]
    found = []
    active = st["numpy"]["active"]
    if NUMPY_TARGET not in active:
        found.append(f"this CPU lacks AVX2 + FMA (x86-64-v3): numpy runs its "
                     f"{'+'.join(st['numpy']['baseline'])} kernels, so results can differ "
                     f"from the records")
    extra = [t for t in active if t != NUMPY_TARGET]
    if extra:
        found.append(f"numpy runs its {'/'.join(extra)} kernels: it was imported before "
                     f"bimanual could pin it; import bimanual first (or start from one of the "
                     f"project's commands)")
    torch_st = st.get("torch")
    if torch_st and torch_st["capability"] not in ("AVX2",):
        found.append(f"torch runs its {torch_st['capability']} kernels: it was imported before "
                     f"bimanual could pin it (ATEN_CPU_CAPABILITY=avx2); import bimanual first")
    return found


_WARNED: list[str] = []


def warn_once() -> None:
    """`warn_if_unpinned` the first time a process makes an env (a library user's script that
    imported numpy before bimanual learns it here)."""
    if not _WARNED:
        _WARNED.append("done")
        warn_if_unpinned()


def warn_if_unpinned(what: str = "this process") -> list[str]:
    """Print one line per problem (to stderr); returns them."""
    found = state()["problems"]
    for line in found:
        print(f"warning: numerics of {what} are not pinned: {line}", file=sys.stderr)
    return found
