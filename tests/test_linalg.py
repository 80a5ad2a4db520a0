"""The simulation path's linear algebra: right, and never through BLAS or LAPACK.

OpenBLAS picks its kernels by CPU (or by OPENBLAS_CORETYPE), so a rollout that reached it
would change bits from machine to machine. The check is direct: a small library that defines
every BLAS and LAPACK symbol numpy imports, each ending the process with its name, is
preloaded (LD_PRELOAD puts it ahead of numpy's OpenBLAS), and an expert episode plus a
batched env rollout must still finish. A matmul in the same process must not (the control).
"""
from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bimanual import linalg

ROOT = Path(__file__).resolve().parents[1]


def test_products_match_numpy():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 2, 12, 13))
    x, m = rng.normal(size=(4, 2, 13)), rng.normal(size=(13, 6))
    r, v = rng.normal(size=(4, 2, 1, 3, 3)), rng.normal(size=(4, 2, 5, 3))
    np.testing.assert_allclose(linalg.rotate(r, v), (r @ v[..., None])[..., 0], rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(linalg.matvec(a, x), (a @ x[..., None])[..., 0], rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(linalg.vecmat(x, m), x @ m, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(linalg.norm(x), np.linalg.norm(x, axis=-1), rtol=1e-14)
    assert linalg.norm(x, keepdims=True).shape == (4, 2, 1)


@pytest.mark.parametrize("rank", [12, 9, 1])
def test_jacobi_eigh_matches_lapack(rank):
    rng = np.random.default_rng(rank)
    g = rng.normal(size=(12, rank))
    a = g @ g.T  # symmetric positive semi-definite of the given rank, like J M^-1 J^T
    w, v = linalg.eigh(a)
    w_ref = np.linalg.eigh(a)[0]
    np.testing.assert_allclose(w, w_ref, atol=1e-10 * np.abs(w_ref).max())
    np.testing.assert_allclose(v @ np.diag(w) @ v.T, a, atol=1e-10 * np.abs(a).max())
    np.testing.assert_allclose(v.T @ v, np.eye(12), atol=1e-12)
    assert np.all(np.diff(w) >= 0)


def _openblas() -> tuple[Path, list[str]]:
    """numpy's bundled OpenBLAS and the BLAS/LAPACK names numpy's extension modules import."""
    base = Path(np.__file__).parent
    lib = sorted(glob.glob(str(base.parent / "numpy.libs" / "*openblas*.so*")))
    names = set()
    for so in glob.glob(str(base / "**" / "*.so"), recursive=True):
        names.update(re.findall(rb"\b(scipy_[a-z0-9_]+?64_)\x00", Path(so).read_bytes()))
    return Path(lib[0]) if lib else None, sorted(n.decode() for n in names if b"openblas" not in n)


# A counting interposer: each symbol adds one to its counter and jumps to OpenBLAS's own (numpy
# calls BLAS once while importing, a sanity check, so a trap that only failed could not load).
TRAP = r"""
#include <dlfcn.h>
#include <stdlib.h>
#define N %(n)d
static const char *names[N] = {%(names)s};
__attribute__((visibility("hidden"))) void *real[N];
__attribute__((visibility("hidden"))) long counts[N];
__attribute__((constructor)) static void resolve(void) {
    void *lib = dlopen(getenv("BLAS_TRAP_LIB"), RTLD_LAZY | RTLD_LOCAL);
    if (!lib) abort();
    for (int i = 0; i < N; i++) if (!(real[i] = dlsym(lib, names[i]))) abort();
}
int trap_n(void) { return N; }
const char *trap_name(int i) { return names[i]; }
long trap_count(int i) { return counts[i]; }
%(stubs)s
"""
STUB = r"""__asm__(".globl %(s)s\n.type %(s)s,@function\n%(s)s:\n"
        "  lock incq counts+%(off)d(%%rip)\n  jmp *real+%(off)d(%%rip)\n");"""


@pytest.fixture(scope="module")
def trap(tmp_path_factory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or sys.platform != "linux" or os.uname().machine != "x86_64":
        pytest.skip("the BLAS trap needs a C compiler on x86-64 Linux")
    lib, names = _openblas()
    assert lib is not None and "scipy_cblas_dgemm64_" in names and "scipy_dsyevd_64_" in names
    stubs = "\n".join(STUB % {"s": n, "off": 8 * i} for i, n in enumerate(names))
    src = TRAP % {"n": len(names), "names": ", ".join(f'"{n}"' for n in names), "stubs": stubs}
    folder = tmp_path_factory.mktemp("blas-trap")
    (folder / "trap.c").write_text(src)
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-o", str(folder / "trap.so"),
                    str(folder / "trap.c"), "-ldl"], check=True)
    return folder / "trap.so"


# the code under test runs between two readings of the counters; any call is named
HARNESS = """
import ctypes, os, sys
import bimanual
import numpy as np
_trap = ctypes.CDLL(os.environ["LD_PRELOAD"])
_trap.trap_name.restype = ctypes.c_char_p
_trap.trap_count.restype = ctypes.c_long
def _counts():
    return {_trap.trap_name(i).decode(): _trap.trap_count(i) for i in range(_trap.trap_n())}
_before = _counts()
%s
_calls = {k: v - _before[k] for k, v in _counts().items() if v != _before[k]}
print("BLAS calls:", _calls)
sys.exit(86 if _calls else 0)
"""


def _run_trapped(trap: Path, code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    lib, _ = _openblas()
    env = dict(os.environ, LD_PRELOAD=str(trap), BLAS_TRAP_LIB=str(lib), PYTHONPATH=str(ROOT),
               WANDB_MODE="disabled")
    return subprocess.run([sys.executable, "-c", HARNESS % code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)


def test_the_trap_counts_a_matmul_and_an_eigh(trap, tmp_path):
    out = _run_trapped(trap, "a = np.eye(3) + 1.0\nb = a @ a\nnp.linalg.eigh(a)", tmp_path)
    assert out.returncode == 86, out.stderr[-3000:]
    assert "'scipy_cblas_dgemm64_': 1" in out.stdout and "scipy_dsyevd_64_" in out.stdout


@pytest.mark.slow
def test_simulation_path_reaches_no_blas(trap, tmp_path):
    code = """
from pathlib import Path
from bimanual import make_env
from bimanual.config import load_env_config
from bimanual.dataset import load_dataset
from bimanual.demos import ensure_dataset, load_demos

cfg = load_env_config("high_noise")
ensure_dataset(cfg, "train", 1, "ds", "orig", seed=0, workers=1, progress=False)
ds = load_dataset("ds/reference/high_noise/train")
demos = load_demos(sorted(Path("orig").rglob("*.npz"))[0])
env = make_env("high_noise", num_envs=2, horizon=30, seed=0, demos=demos, progress=False)
env.rollout(30)
print("finished", ds.n_episodes, ds.meta["lengths"])
"""
    out = _run_trapped(trap, code, tmp_path)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    assert "finished 1" in out.stdout
