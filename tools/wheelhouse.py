"""Wheels for a node that has its own PyTorch and no package index (a typical GPU node).

    python tools/wheelhouse.py download --python python3.12 [--simulator]  # -> wheelhouse/py312/
    python tools/wheelhouse.py check --python 3.12                          # a complete set?
    python tools/wheelhouse.py install [--target DIR]                       # pip --no-index
    python tools/wheelhouse.py lock                                         # requirements.lock

The algorithm stack (`STACK`: torchrl, tensordict, hydra-core, omegaconf, antlr4, diffusers,
optuna) and what it needs besides torch and numpy, at the versions of `requirements.lock`,
as wheels for the given Python on x86_64 Linux. torch, numpy and torch's own needs (nvidia-*,
triton, sympy, ...) are taken as present: they come with the node's PyTorch. `--simulator`
adds the simulator stack (mujoco, dm-control and theirs), which the GPU check does not need.
A package published only as source (antlr4 4.9.3) is built here into a pure-Python wheel.
`check` resolves the set as pip would on the node: `--no-index --only-binary=:all:` for that
Python, with stand-in wheels for torch, numpy and what they bring.
"""
from __future__ import annotations

import argparse
import importlib.metadata as md
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
STACK = ["torchrl", "tensordict", "hydra-core", "omegaconf", "antlr4-python3-runtime",
         "diffusers", "optuna"]
SIMULATOR = ["mujoco", "dm-control"]
PRESENT = ["torch", "numpy"]  # the node's own, with everything they need
NODE_TORCH = "2.11.0"  # the oldest PyTorch the ranges admit: what `check` assumes the node has
PLATFORMS = ["manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64",
             "linux_x86_64"]


def lock_pins() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        if "==" in line and not line.startswith("#"):
            name, version = line.split("==", 1)
            pins[canonicalize_name(name)] = version.strip()
    return pins


def closure(roots: list[str], python: str, exclude: set[str] = frozenset()) -> set[str]:
    """The names `roots` need (themselves included) for Python `python` (e.g. "3.12"),
    from the installed distributions' metadata, stopping at `exclude`."""
    env = dict(default_environment(), python_version=python, python_full_version=f"{python}.0",
               extra="")
    seen, todo = set(), [canonicalize_name(r) for r in roots]
    while todo:
        name = todo.pop()
        if name in seen or name in exclude:
            continue
        seen.add(name)
        for spec in md.distribution(name).requires or []:
            req = Requirement(spec)
            if req.marker is None or req.marker.evaluate(env):
                todo.append(canonicalize_name(req.name))
    return seen


def wanted(python: str, simulator: bool) -> dict[str, str]:
    """name -> version of the wheels a node with torch and numpy lacks."""
    present = closure(PRESENT, python)
    names = closure(STACK + (SIMULATOR if simulator else []), python, exclude=present)
    pins = lock_pins()
    missing = sorted(n for n in names if n not in pins)
    if missing:
        raise SystemExit(f"error: {', '.join(missing)} not in {LOCK.name}: run `make lock`")
    return {n: pins[n] for n in sorted(names)}


def py_tag(python: str) -> str:
    return "py" + python.replace(".", "")


def python_version(interpreter: str) -> str:
    """"3.12" from `python3.12` or a version given as such."""
    if re.fullmatch(r"\d+\.\d+", interpreter):
        return interpreter
    out = subprocess.run([interpreter, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"error: cannot run {interpreter!r}; give --python 3.12 or an interpreter")
    return out.stdout.strip()


def pip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pip", *args], capture_output=True, text=True)


def download(python: str, out: Path, simulator: bool) -> Path:
    folder = out / py_tag(python)
    folder.mkdir(parents=True, exist_ok=True)
    abi = "cp" + python.replace(".", "")
    for name, version in wanted(python, simulator).items():
        args = ["download", "--no-deps", "--only-binary=:all:", "--python-version", python,
                "--implementation", "cp", "--abi", abi, "--abi", "abi3", "--abi", "none",
                *[a for p in PLATFORMS for a in ("--platform", p)], "-d", str(folder),
                f"{name}=={version}"]
        got = pip(*args)
        if got.returncode != 0:  # published only as source: build a pure-Python wheel here
            built = pip("wheel", "--no-deps", "-w", str(folder), f"{name}=={version}")
            wheels = sorted(folder.glob(f"{name.replace('-', '_')}-{version}-*.whl"))
            if built.returncode != 0 or not wheels or not wheels[-1].name.endswith("py3-none-any.whl"):
                raise SystemExit(f"error: no wheel of {name}=={version} for Python {python}:\n"
                                 f"{got.stderr[-1500:]}")
        print(f"{name}=={version}", flush=True)
    size = sum(f.stat().st_size for f in folder.glob("*.whl"))
    print(f"{folder}: {len(list(folder.glob('*.whl')))} wheels, {size / 1e6:.1f} MB")
    return folder


def stand_in(folder: Path, name: str, version: str) -> None:
    """An empty wheel that only says `name` `version` is installed (for `check`)."""
    dist = f"{name}-{version}.dist-info"
    with zipfile.ZipFile(folder / f"{name}-{version}-py3-none-any.whl", "w") as z:
        z.writestr(f"{dist}/METADATA", f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
        z.writestr(f"{dist}/WHEEL", "Wheel-Version: 1.0\nGenerator: stand-in\nRoot-Is-Purelib: true\n"
                                    "Tag: py3-none-any\n")
        z.writestr(f"{dist}/RECORD", "")


def check(python: str, out: Path, simulator: bool) -> None:
    folder = out / py_tag(python)
    pins = lock_pins()
    with tempfile.TemporaryDirectory() as tmp:
        for name in sorted(closure(PRESENT, python)):  # torch, numpy and what they bring
            version = NODE_TORCH if name == "torch" else pins.get(name, md.version(name))
            stand_in(Path(tmp), name.replace("-", "_"), version)
        got = pip("install", "--dry-run", "--ignore-installed", "--no-index", "--only-binary=:all:",
                  "--python-version", python, "--target", str(Path(tmp) / "t"),
                  "--find-links", str(folder), "--find-links", tmp,
                  *(STACK + (SIMULATOR if simulator else [])))
    if got.returncode != 0:
        raise SystemExit(f"error: {folder} is not a complete set for Python {python}:\n"
                         f"{got.stderr[-2000:]}")
    print(f"{folder}: complete for Python {python} (pip --no-index resolves "
          f"{', '.join(STACK + (SIMULATOR if simulator else []))} beside torch and numpy)")


def install(out: Path, target: Path | None) -> None:
    python = "%d.%d" % sys.version_info[:2]
    folder = out / py_tag(python)
    if not folder.is_dir():
        raise SystemExit(f"error: no {folder}: run `make wheelhouse PY=python{python}` on a "
                         f"machine with a package index and copy {out}/ here")
    if target is None:  # beside this interpreter's torch: pip resolves against it
        args = ["install", "--no-index", "--find-links", str(folder), *STACK]
    else:  # a folder of its own: every wheel of the set, resolution already checked
        args = ["install", "--no-index", "--no-deps", "--target", str(target),
                *map(str, sorted(folder.glob("*.whl")))]
    got = pip(*args)
    if got.returncode != 0:
        raise SystemExit(f"error: offline install failed:\n{got.stderr[-2000:]}")
    print(f"installed the algorithm stack from {folder}" + (f" into {target}" if target else ""))


def lock() -> None:
    frozen = pip("freeze", "--exclude-editable")
    if frozen.returncode != 0:
        raise SystemExit(frozen.stderr)
    LOCK.write_text("# What `make install` and CI install (pip freeze of the project's .venv, "
                    "Python 3.11, x86_64).\n# Regenerate with `make lock` after changing "
                    "dependencies in pyproject.toml.\n" + frozen.stdout)
    print(f"wrote {LOCK}")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("command", choices=["download", "check", "install", "lock"])
    p.add_argument("--python", default="%d.%d" % sys.version_info[:2],
                   help="the node's Python: an interpreter (python3.12) or a version (3.12)")
    p.add_argument("--out", type=Path, default=ROOT / "wheelhouse")
    p.add_argument("--simulator", action="store_true", help="also the simulator stack")
    p.add_argument("--target", type=Path, default=None, help="install: into this folder")
    a = p.parse_args(argv)
    if a.command == "lock":
        return lock()
    if a.command == "install":
        return install(a.out, a.target)
    python = python_version(a.python)
    if a.command == "download":
        download(python, a.out, a.simulator)
    check(python, a.out, a.simulator)


if __name__ == "__main__":
    main()
