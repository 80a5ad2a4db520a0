"""Where an evaluation's rollouts start: original demos named by seed and checksum.

Rollout i of evaluation k under seed S starts from demo `first_starts(...)[i]` of a set of n
original demos (the training split's, in the paper's protocol). A set is recorded as each
demo's seed and sha256 (`starts_record`), so an evaluation needs none of the data it came
with: the demos its rollouts start from are taken from a local copy when their checksums
agree, else regenerated from their seeds (a scripted pick-up each, about a second), and
checked. Training runs keep such a record (`starts.json`); the benchmark builds one from the
expert dataset's metadata for policies trained elsewhere (`bimanual.benchmark`).
"""
from __future__ import annotations

import logging
from pathlib import Path

from bimanual.course import demo_checksum, load_demos

log = logging.getLogger("train")


def starts_record(demos, split: str, tag: str) -> dict:
    """A set of original demos as data: each one's seed and checksum, in order, and where
    they live (`<originals>/<tag>/<split>.npz`; tag `imported`: not regenerable)."""
    return {"split": split, "demo_fingerprint": tag, "regenerable": tag != "imported",
            "demo_seeds": [int(d.seed) for d in demos],
            "checksums": [demo_checksum(d) for d in demos]}


class Starts:
    """The original demos an evaluation's rollouts start from, and how they were checked:
    `demos` (a list for `make_env`; None where no rollout starts), `source` (where they came
    from), `differing` (rollouts whose start differs from the recorded one), `checked` (False:
    no checksums to compare with)."""

    def __init__(self, demos, source: str, differing: list[int], checked: bool):
        self.demos, self.source, self.differing, self.checked = demos, source, differing, checked


def from_record(record: dict, originals: str | Path, env_cfg, seed: int, k: int,
                rollouts: int) -> Starts:
    """The starts of evaluation k's first `rollouts` rollouts under `seed`, for the set of
    demos `record` names (its `checksums` may be None: then they are not checked)."""
    from bimanual import seeding
    from bimanual.demos import generate_demos
    from bimanual.env import first_starts

    n, want = len(record["demo_seeds"]), record.get("checksums")
    rows = first_starts(seeding.stream(seed, seeding.Purpose.EVALUATION, k), rollouts, n)
    needed = sorted(set(rows))
    local = Path(originals) / record["demo_fingerprint"] / f"{record['split']}.npz"
    demos: list = [None] * n
    source = None
    if local.exists():
        try:
            found = load_demos(local)
        except ValueError:
            found = []
        if len(found) == n and all(int(found[j].seed) == record["demo_seeds"][j] and
                                   (want is None or demo_checksum(found[j]) == want[j])
                                   for j in needed):
            demos, source = found, f"the original demos at {local}"
    if source is None:
        if not record.get("regenerable", True):
            raise ValueError(f"the starts are imported demos, which cannot be regenerated; put "
                             f"them at {local}")
        log.info("regenerating the %d original demos these %d rollouts start from", len(needed),
                 rollouts)
        made = generate_demos(env_cfg, [record["demo_seeds"][j] for j in needed], progress=False)
        for j, d in zip(needed, made):
            demos[j] = d
        source = ("original demos regenerated here from their seeds" +
                  (f" ({local} holds another set)" if local.exists() else ""))
    if want is None:
        return Starts(demos, source, [], False)
    differing = [i for i, j in enumerate(rows) if demo_checksum(demos[j]) != want[j]]
    return Starts(demos, source, differing, True)
