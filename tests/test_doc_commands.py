"""Every shell command in README.md and docs/*.md works as written.

A command is a line of a ```bash block, a `$ ` line of any block, or an inline code span that
starts with `python`, `.venv/bin/python` or `make`. Each one is either

* RUN: cheap, so it is run literally (at smoke size) in a temporary copy of the repository, or
* CHECKED without running: a `make` target by `make -n`, a `train.py` / `evaluate.py` /
  `video.py` command by composing its config (`--cfg job`; a sweep's first point), a
  `python -m <module>` command by `--help`.

A command that is neither (another program) fails the test naming its file and line, and so
does a placeholder (`<run dir>`) the test cannot fill. Optional parts in brackets
(`[rollouts=3]`) are left out; placeholders get a real value (a shipped run record, a level).
A command the page shows failing (the next line is `error: ...`, or `#   error: ...` in a bash
block) must fail with exactly that line. Everything runs in a copy of the repository as a
fresh clone has it; the guide's commands (docs/adding-an-algorithm.md) in a copy with its
files written, as a reader who followed it has.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORD = "results/paper/bc/zero_noise/paper/demos200_seed0"  # a shipped run record
PLACEHOLDERS = {
    "run dir": RECORD, "run": RECORD, "runs": "results/paper", "dest": "{tmp}/records",
    "name": "bc", "algo": "bc", "level": "zero_noise", "env": "zero_noise", "N": "2",
    "variant": "reference", "file": "{tmp}/export", "episodes": "2", "campaign": "evidence_cpu",
    "a": "act", "s": "0", "record": RECORD, "folder": "{tmp}",
    "module:factory": "my_policies:make_hold_still",
}
RUN = {  # cheap commands, run as written in a copy of the repository
    "python train.py experiment=smoke",
    "python train.py experiment=smoke algo=act",
    "python train.py experiment=smoke algo=mean",
    "python train.py --help",
    "python -m sweeps.covering k=12 strength=3",
}
# a sweep whose points come from its experiment's own sweeper: its first point
SWEEP_FIRST_POINT = {"experiment=sensitivity": ["sensitivity.row=0"]}
# files an earlier documented step writes (sweeps.hp_analysis writes a study's best set)
PREREQUISITES = {"conf/train/tuned/bc_zero_noise.yaml": "# @package algo\nlr: 0.0005\n"}
ENTRY_POINTS = ("train.py", "evaluate.py", "video.py")


@dataclass(frozen=True)
class Command:
    page: str
    line: int
    text: str
    expect: str | None = None  # the error line the page shows it printing

    def where(self) -> str:
        return f"{self.page}:{self.line}: {self.text}"


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def commands() -> list[Command]:
    out = []
    for page in pages():
        text = page.read_text()
        name = str(page.relative_to(ROOT))
        for m in re.finditer(r"```(\w*)\n(.*?)```", text, re.S):
            first = text[:m.start()].count("\n") + 2
            lines = [ln.strip() for ln in m.group(2).splitlines()] + [""]
            for i, ln in enumerate(lines[:-1]):
                after = lines[i + 1].lstrip("# ").strip()
                expect = after if after.startswith("error:") else None
                if m.group(1) == "bash" and ln and not ln.startswith("#"):
                    out.append(Command(name, first + i, re.split(r"\s+#\s", ln)[0].strip(), expect))
                elif ln.startswith("$ "):
                    out.append(Command(name, first + i, ln[2:].strip(), expect))
        prose = re.sub(r"```.*?```", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
        for m in re.finditer(r"`((?:\.venv/bin/)?python [^`]+|make [^`]+)`", prose):
            out.append(Command(name, prose[:m.start()].count("\n") + 1, " ".join(m.group(1).split())))
    return out


def normalise(cmd: Command) -> str:
    """The command as it runs: optional [...] parts dropped, placeholders filled, `\\|` -> `|`."""
    text = cmd.text.replace("\\|", "|").replace(".venv/bin/python", "python")
    text = re.sub(r"\s*\[[^\]]*\]", "", text)

    def fill(m):
        key = m.group(1)
        if key not in PLACEHOLDERS:
            raise AssertionError(f"{cmd.where()}: no value for the placeholder <{key}>; add it "
                                 f"to PLACEHOLDERS in {Path(__file__).name}")
        return PLACEHOLDERS[key]

    return re.sub(r"<([^<>]+)>", fill, text).strip()


def kind(text: str) -> str | None:
    """run | make | entry | module, or None for a command this test cannot check."""
    if text in RUN:
        return "run"
    words = text.split()
    if words[0] == "make":
        return "make"
    if words[0] == "python" and len(words) > 1:
        if words[1] in ENTRY_POINTS:
            return "entry"
        if words[1] == "-m" and len(words) > 2:
            return "module"
    return None


def first_point(args: list[str]) -> list[str]:
    """A sweep's first job: `-m` dropped, `a,b` -> `a`, `range(3)` -> `0`."""
    out = []
    for a in args:
        if a in ("-m", "--multirun"):
            continue
        if "=" in a and not a.startswith("-"):
            key, value = a.split("=", 1)
            if m := re.fullmatch(r"range\((\d+)(?:,\s*\d+)*\)", value):
                value = "0" if "," not in m.group(0) else m.group(1)
            elif "," in value and not value.startswith(("[", "{", "'", '"')):
                value = value.split(",")[0]
            a = f"{key}={value}"
        out.append(a)
    return out


def check_argv(text: str, tmp: Path) -> list[str]:
    """The argv that checks (or, for RUN, runs) a normalised command."""
    text = text.replace("{tmp}", str(tmp))
    words = text.split()
    k = kind(text)
    if k == "make":
        return ["make", "--no-print-directory", "-n", *words[1:]]
    if k == "run":
        return [sys.executable, *words[1:]]
    if k == "entry":
        args = first_point(words[2:])
        if {"-m", "--multirun"} & set(words):
            args += [a for w in words for a in SWEEP_FIRST_POINT.get(w, [])]
        if {"--help", "-h", "--cfg"} & set(args):
            return [sys.executable, words[1], *args]
        return [sys.executable, words[1], *args, "--cfg", "job"]
    return [sys.executable, "-m", words[2], "--help"]


def test_every_command_is_run_or_checked():
    cmds = commands()
    assert len(cmds) > 50  # the pages really were read
    neither = [c.where() for c in cmds if kind(normalise(c)) is None]
    assert not neither, "commands this test can neither run nor check:\n" + "\n".join(neither)
    ran = {normalise(c) for c in cmds} & RUN
    assert ran == RUN, f"RUN lists commands no page has: {sorted(RUN - ran)}"


def test_the_guides_optional_files_are_found():
    files = guide_files()
    assert {"conf/train/hparams_search/mean.yaml", "conf/sensitivity/mean.yaml",
            "algorithms/mean.py"} <= set(files)
    assert files["conf/sensitivity/mean.yaml"].startswith("batch_size: numeric")


def test_a_command_edited_wrong_is_caught(tmp_path):
    bad = Command("docs/x.md", 3, "python train.py algo=bcc")
    got = subprocess.run(check_argv(normalise(bad), tmp_path), cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert got.returncode != 0 and "algo=bcc is not an option" in got.stderr
    assert kind(normalise(Command("docs/x.md", 4, "pip install bimanual"))) is None
    with pytest.raises(AssertionError, match="docs/x.md:5: .*<mystery>"):
        normalise(Command("docs/x.md", 5, "python evaluate.py run=<mystery>"))
    assert first_point(["-m", "algo=bc,dagger", "seed=range(3)", "x=[1,2]"]) == [
        "algo=bc", "seed=0", "x=[1,2]"]


GUIDE = "docs/adding-an-algorithm.md"


def guide_files() -> dict[str, str]:
    """The guide's example files and its optional ones (a search space, a sensitivity design:
    "`conf/...yaml` (then ...):" followed by a block); the Slurm entry edits a file, so it is
    left out (its command only composes with the entry there)."""
    from test_adding_an_algorithm import example_files

    text = (ROOT / GUIDE).read_text()
    optional = text[text.index("### Optional"):]
    found = re.findall(r"`((?:conf/train/hparams_search|conf/sensitivity)/[^`]+\.yaml)`[^`]*?(?:`[^`]*`[^`]*?)*:\n\n```\w*\n(.*?)^```",
                       optional, re.M | re.S)
    return {**example_files(), **dict(found)}


def copy_of_repository(dest: Path, guide: bool) -> Path:
    """The tracked and untracked (not ignored) files, as a fresh clone would have them, plus
    what a reader has written by then: a tuned set, and with `guide` the guide's files."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, dest / f)
    for path, text in {**PREREQUISITES, **(guide_files() if guide else {})}.items():
        (dest / path).write_text(text)
    return dest


@pytest.mark.slow
def test_every_documented_command_works(tmp_path):
    cmds = commands()
    checks: dict[str, list[Command]] = {}
    for c in cmds:
        checks.setdefault(normalise(c), []).append(c)
    plain = copy_of_repository(tmp_path / "repo", guide=False)
    followed = copy_of_repository(tmp_path / "guide", guide=True)

    def attempt(text: str):
        repo = followed if any(c.page == GUIDE for c in checks[text]) else plain
        env = dict(os.environ, PYTHONPATH=str(repo), WANDB_MODE="disabled")
        got = subprocess.run(check_argv(text, tmp_path), cwd=repo, capture_output=True,
                             text=True, timeout=900, env=env)
        return text, got

    def wrong(text: str, got) -> bool:
        expect = checks[text][0].expect
        if expect is None:
            return got.returncode != 0
        return got.returncode != 2 or got.stderr.strip() != expect

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(attempt, sorted(checks)))
    failed = [f"{checks[t][0].where()}\n  ran: {' '.join(check_argv(t, tmp_path))}\n  "
              f"{(g.stderr or g.stdout).strip().splitlines()[-1:] }"
              for t, g in results if wrong(t, g)]
    n_run = sum(kind(t) == "run" for t in checks)
    print(f"{len(cmds)} commands ({len(checks)} distinct): {n_run} run, {len(checks) - n_run} checked")
    assert not failed, "documented commands that do not work:\n" + "\n".join(failed)
