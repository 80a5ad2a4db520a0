"""Which code and libraries made a result. A stored evaluation that a later checkout no longer
reproduces rollout for rollout is then explained by the record (another commit, uncommitted
edits, another MuJoCo or torch: contact dynamics amplify any change of floating-point order),
not by guesswork; and one that the same code fails to reproduce is a bug to report."""
from __future__ import annotations

import importlib.metadata
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the libraries whose numerics decide a rollout
PACKAGES = ("torch", "torchrl", "tensordict", "mujoco", "dm-control", "numpy")


# what counts as the code: everything tracked but `results/` (records and carried checkpoints
# are data, and a campaign carrying its checkpoint there must not mark a run as edited code)
CODE_PATHS = (".", ":(exclude)results")


def git(*args: str) -> str | None:
    try:
        # no optional locks: concurrent runs of a multirun must not contend for git's index
        out = subprocess.run(["git", "--no-optional-locks", "-C", str(ROOT), *args],
                             capture_output=True, text=True,
                             timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def uncommitted_code() -> str | None:
    """`git status` of the tracked code (None outside a git checkout): empty when the code is
    the commit's."""
    return git("status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS)


def code_version() -> dict:
    """{commit, dirty, packages}: commit and dirty are None outside a git checkout; dirty
    means tracked code differs from the commit (ignored outputs, data and `results/` never
    count)."""
    commit = git("rev-parse", "HEAD")
    status = uncommitted_code() if commit else None
    packages = {}
    for name in PACKAGES:
        try:
            packages[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            packages[name] = None
    from bimanual import cpu_numerics
    from bimanual.seeding import SCHEME

    return {"commit": commit, "dirty": None if status is None else bool(status),
            "packages": packages, "seed_scheme": SCHEME, "numerics": cpu_numerics.state()}


def numerics_differences(recorded: dict | None, current: dict | None) -> list[str]:
    """Why CPU kernels may make a result differ: [] when both were pinned (then the CPU model
    does not matter) or both unpinned on the same CPU model."""
    if current is None:
        return []
    if recorded is None:
        return ["it was made before runs recorded their CPU numerics (kernels chosen by that "
                "machine's CPU)"]
    if recorded.get("pinned") and current.get("pinned"):
        return []
    found = []
    for who, rec in (("it was made", recorded), ("this process runs", current)):
        if not rec.get("pinned"):
            why = "; ".join(rec.get("problems") or []) or f"{rec.get('mode')} mode"
            found.append(f"{who} with unpinned CPU numerics on {rec.get('cpu')} ({why})")
    if not recorded.get("pinned") and not current.get("pinned") \
            and recorded.get("cpu") == current.get("cpu"):
        return []
    return found


def differences(recorded: list[dict] | None, current: dict) -> list[str]:
    """How the code that made a result (one record per training session: a resumed run may
    have several) differs from `current`; [] when they are the same, clean commit."""
    if not recorded:
        return ["the run records no code version (it was made before runs recorded one)"]
    found = []
    for rec in recorded:
        if rec.get("commit") != current["commit"]:
            found.append(f"commit {str(rec.get('commit'))[:12]} made it, this checkout is "
                         f"{str(current['commit'])[:12]}")
        if rec.get("dirty"):
            found.append("uncommitted edits when it was made")
        if current["dirty"]:
            found.append("uncommitted edits here")
        if rec.get("seed_scheme", 1) != current.get("seed_scheme", 1):
            found.append(f"its random draws followed seed scheme {rec.get('seed_scheme', 1)}, this "
                         f"code follows {current.get('seed_scheme', 1)}" + (
                             " (scheme 1 drew over the whole batch, so a rollout depended on the "
                             "rollouts beside it)" if rec.get("seed_scheme", 1) == 1 else ""))
        found += numerics_differences(rec.get("numerics"), current.get("numerics"))
        for name, version in current["packages"].items():
            if rec.get("packages", {}).get(name) != version:
                found.append(f"{name} {rec.get('packages', {}).get(name)} made it, this is {version}")
    return list(dict.fromkeys(found))


def why_not_reproduced(recorded: list[dict] | None, current: dict | None = None) -> list[str]:
    """The reasons a stored result is not made again by `current` (default: this checkout)."""
    return differences(recorded, current or code_version()) or [
        "same clean commit and libraries: this is a reproducibility bug, please report it"]
