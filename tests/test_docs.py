"""The documentation stays a short landing page plus self-contained pages under docs/.

* README.md is at most 250 lines (the rest belongs in docs/);
* every relative link of README.md and docs/*.md (pictures included) reaches a file of the
  repository, and a `#anchor` a heading of that file (GitHub's slug rules);
* no page cites a document outside the repository: no "ref §N" or "SPEC" sections, no issue
  or pull-request numbers, no commit hashes (7 or more hex digits, letters and digits mixed);
* every docs page is listed in the index, docs/README.md.

The checks are plain functions over text, tested on bad samples below, so each can be seen to
fail.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
MAX_README_LINES = 250


def pages() -> list[Path]:
    return [README, *sorted(DOCS.glob("*.md"))]


# ------------------------------------------------------------------------------ helpers
FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.S | re.M)
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1", re.S)
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")
REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$", re.M)
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$", re.M)


def without_code(text: str) -> str:
    """Markdown with fenced blocks and inline code spans blanked (links there are not links)."""
    text = FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    return INLINE_CODE.sub("", text)


def links(text: str) -> list[str]:
    """Targets of the inline links, pictures and reference definitions outside code."""
    prose = without_code(text)
    return [t for t in LINK.findall(prose) + REF_DEF.findall(prose) if t]


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text: markup dropped, lower case, every character but
    letters, digits, `_`, `-` and spaces removed, spaces to `-`."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)   # [text](url) -> text
    text = text.replace("`", "").replace("*", "")
    text = re.sub(r"<[^>]+>", "", text).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading's anchor, with GitHub's -1, -2, ... for repeated headings."""
    seen: dict[str, int] = {}
    out = set()
    for _, title in HEADING.findall(FENCE.sub("", text)):
        base = slug(title)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def broken_links(page: Path, text: str | None = None) -> list[str]:
    """The relative links of `page` whose file or anchor does not exist."""
    text = page.read_text(encoding="utf-8") if text is None else text
    bad = []
    for target in links(text):
        if SCHEME.match(target) or target.startswith("//"):
            continue  # an absolute URL (the paper): not a file of the repository
        path, _, anchor = target.partition("#")
        if not path:  # an anchor of this page
            if anchor not in anchors(text):
                bad.append(f"{target}: no heading with anchor #{anchor} in {page.name}")
            continue
        dest = (page.parent / path).resolve()
        if not dest.exists():
            bad.append(f"{target}: no file {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest}")
            continue
        if anchor:
            if not dest.is_file() or dest.suffix != ".md":
                bad.append(f"{target}: an anchor into {dest.name}, which is not a markdown file")
            elif anchor not in anchors(dest.read_text(encoding="utf-8")):
                bad.append(f"{target}: no heading with anchor #{anchor} in {dest.name}")
    return bad


CITATIONS = {
    "a 'ref §' citation": re.compile(r"\bref\.?\s*§", re.I),
    "a SPEC citation": re.compile(r"\bSPEC\b"),
    "a numbered section of an outside document": re.compile(r"§\s*\d"),
    "an issue number": re.compile(r"\bissues?\s*(?:no\.?\s*)?#?\s*\d+\b", re.I),
    "a pull-request number": re.compile(r"\b(?:PR|pull request)\s*#?\s*\d+\b", re.I),
    "a #number reference": re.compile(r"(?<![\w&#/])#\d+\b"),
    "a commit hash": re.compile(r"(?<![\w/-])(?=[0-9a-fA-F]*[a-fA-F])(?=[0-9a-fA-F]*\d)"
                                r"[0-9a-fA-F]{7,}(?![\w-])"),
}


def citations(text: str) -> list[str]:
    """What in `text` points at a document outside the repository (the whole text is
    scanned, code included: a command's comment may not cite one either)."""
    found = []
    for n, line in enumerate(text.splitlines(), 1):
        for what, pattern in CITATIONS.items():
            for m in pattern.finditer(line):
                found.append(f"line {n}: {what}: {m.group(0)!r}")
    return found


# -------------------------------------------------------------------------------- tests
def test_the_readme_is_a_short_landing_page():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES}): move detail into docs/"


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_anchor_resolves(page):
    assert broken_links(page) == []


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_citation_of_outside_documents(page):
    assert citations(page.read_text(encoding="utf-8")) == []


SOURCE_CITATIONS = ("a 'ref §' citation", "a SPEC citation",
                    "a numbered section of an outside document", "an issue number",
                    "a pull-request number")


def source_files() -> list[Path]:
    """The project's own code and config (not the committed run records, not the venv)."""
    roots = ["bimanual", "algorithms", "sweeps", "hydra_plugins", "tools", "tests", "conf"]
    files = [ROOT / f for f in ("train.py", "evaluate.py", "video.py", "Makefile", "pyproject.toml")]
    for r in roots:
        files += [p for p in (ROOT / r).rglob("*") if p.suffix in (".py", ".yaml", ".md", ".cfg")]
    return [f for f in files if f.is_file() and f != Path(__file__)]


def test_no_citation_of_outside_documents_in_the_code():
    bad = []
    for f in source_files():
        for line in citations(f.read_text(encoding="utf-8")):
            if line.split(": ")[1] in SOURCE_CITATIONS:
                bad.append(f"{f.relative_to(ROOT)} {line}")
    assert bad == []


def test_every_docs_page_is_in_the_index():
    index = DOCS / "README.md"
    listed = {(index.parent / t.partition("#")[0]).resolve() for t in links(index.read_text(encoding="utf-8"))
              if not SCHEME.match(t)}
    missing = [p.name for p in sorted(DOCS.glob("*.md")) if p != index and p.resolve() not in listed]
    assert missing == [], f"docs/README.md does not link {missing}"


# ------------------------------------------------------------- the checks can fail
def test_slugs_follow_githubs_rules():
    assert slug("Re-evaluating a saved policy: evaluate.py") == "re-evaluating-a-saved-policy-evaluatepy"
    assert slug("What one run costs at the paper's budget") == "what-one-run-costs-at-the-papers-budget"
    assert slug("The protocol slice (budget=cpu, seeds 0-2, BC and DAgger)") == \
        "the-protocol-slice-budgetcpu-seeds-0-2-bc-and-dagger"
    assert slug("`conf/algo/mean.yaml`") == "confalgomeanyaml"
    assert anchors("# A\n## A\n```\n# not a heading\n```\n### B c\n") == {"a", "a-1", "b-c"}


def test_broken_links_are_found():
    page = DOCS / "probe.md"   # never written: the text is given
    text = ("[ok](task.md) [ok](task.md#scoring-rules) [ok](../README.md) [ok](#here)\n"
            "![ok](img/bc_zero_noise_cpu_demos50_seed0_rollout0.png) [web](https://arxiv.org/abs/2408.06536)\n"
            "`[in code](nowhere.md)`\n```\n[in a block](nowhere.md)\n```\n# Here\n")
    assert broken_links(page, text) == []
    bad = broken_links(page, "[a](nowhere.md) [b](task.md#no-such-heading) [c](#missing)\n"
                             "![d](img/none.png)\n[e]: gone.md\n")
    assert [b.split(":")[0] for b in bad] == ["nowhere.md", "task.md#no-such-heading", "#missing",
                                              "img/none.png", "gone.md"]


def test_citations_are_found():
    bad = ("as in ref §7 phase 5\nthe target (SPEC §8)\nsee SPEC\nfixed in issue 13\n"
           "closes #12\nPR 7 merged\ncommit 2676916a3b4c5d6e\n")
    kinds = [c.split(": ")[1] for c in citations(bad)]
    assert kinds == ["a 'ref §' citation", "a numbered section of an outside document",
                     "a SPEC citation", "a numbered section of an outside document",
                     "a SPEC citation", "an issue number", "a #number reference",
                     "a pull-request number", "a commit hash"]
    fine = ("the paper, Sec. V-B; Table II\n10 000 000 steps, 1000000000 rollouts\n"
            "[anchor](training.md#budgets)\n"
            "seed_scheme 1; `python -m bimanual.demos n=200`; deadline; 0.5 ms\n")
    assert citations(fine) == []


def readme_smoke_lines() -> list[str]:
    """The log lines the README shows for `train.py experiment=smoke` (timestamps cut)."""
    text = (ROOT / "README.md").read_text()
    block = text.split("## Your first run in one minute", 1)[1].split("```\n[train]", 1)[1]
    return [ln for ln in ("[train]" + block.split("```", 1)[0]).splitlines()
            if ln.startswith("[train][INFO] - eval")]


@pytest.mark.slow
def test_the_readmes_smoke_output_is_what_the_code_prints(tmp_path):
    """The README's example output comes from a real run of this code: the same command, in
    a clean data folder, prints the same evaluation lines, character for character (the CPU
    numerics are pinned, so every x86-64 CPU with AVX2 prints the same digits)."""
    from helpers import train

    shown = readme_smoke_lines()
    assert len(shown) == 4  # two evaluations, each in both action modes
    r = train([f"hydra.run.dir={tmp_path}/run"], tmp_path)
    assert r.returncode == 0, r.stderr
    # the progress bar shares the terminal line: find the log lines anywhere in the output
    printed = re.findall(r"\[train\]\[INFO\] - eval [^\r\n]*", r.stdout + r.stderr)
    assert printed == shown
