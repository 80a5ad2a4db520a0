"""Original demonstrations as records: `OriginalDemo` and its `.npz` layout.

An original demo is what one scripted pick-up-and-transfer leaves behind: the flange-pose course
(T x 14 at the control period: left pos, left quat wxyz, right pos, right quat wxyz), the
adapter's start pose, the lift height, and the simulator state right after the grasp and lift.
Episodes start by restoring that state (milliseconds) instead of replaying the pick-up.

The goal of an episode is row T-2 of the course (sample N-2, as in the authors' reference
implementation); the reward's reference at step t is row min(t, T-1). `.npz` files of this
layout (`save_demos` / `load_demos`) can also be imported from elsewhere: required `courses`
(sum T, 14), `lengths`, `start_pos` (n, 3), `start_quat` (n, 4 wxyz), `lift_height` (n);
optional `seeds`, `grasp_states` (n, mjSTATE_INTEGRATION size). Writes are atomic (temporary
file, then rename).

The lowest floor of the task: this module imports no other `bimanual` module but
`bimanual.files` (the atomic writes; standard library only), so the task, the experts, the env
and the generation pipeline (`bimanual.demos`) can all use it.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import zipfile
from pathlib import Path

import numpy as np

from bimanual.files import atomic_write

COURSE_FIELDS = ("left_pos(3)", "left_quat_wxyz(4)", "right_pos(3)", "right_quat_wxyz(4)")


@dataclasses.dataclass
class OriginalDemo:
    seed: int
    course: np.ndarray  # (T, 14)
    start_pos: np.ndarray  # (3,) adapter position before the pick-up
    start_quat: np.ndarray  # (4,) wxyz
    lift_height: float
    grasp_state: np.ndarray | None = None  # mjSTATE_INTEGRATION right after grasp and lift

    def __post_init__(self):
        self.course = np.asarray(self.course, dtype=float)
        if self.course.ndim != 2 or self.course.shape[1] != 14 or len(self.course) < 3:
            raise ValueError(
                f"an original demo's course must be (T >= 3, 14) [{', '.join(COURSE_FIELDS)}]; "
                f"got shape {self.course.shape}")
        if not np.isfinite(self.course).all():
            raise ValueError("an original demo's course contains NaN or inf")

    @property
    def goal_pos(self) -> np.ndarray:
        """(2, 3) final hover positions (sample N-2 as in the reference), left first."""
        row = self.course[-2]
        return np.stack([row[0:3], row[7:10]])

    @property
    def goal_quat(self) -> np.ndarray:
        row = self.course[-2]
        return np.stack([row[3:7], row[10:14]])

    def reference(self, t: int):
        """(pos (2, 3), quat (2, 4)) of the time-indexed reference at step t (clipped)."""
        row = self.course[min(max(t, 0), len(self.course) - 1)]
        return np.stack([row[0:3], row[7:10]]), np.stack([row[3:7], row[10:14]])


def demo_checksum(demo: OriginalDemo) -> str:
    """sha256 of everything an episode started from `demo` depends on (course, start pose,
    lift height, post-grasp state), as float64 bytes: two demos with the same checksum start
    the same episodes bit for bit."""
    h = hashlib.sha256()
    for part in (demo.course, demo.start_pos, demo.start_quat, [demo.lift_height],
                 demo.grasp_state if demo.grasp_state is not None else []):
        h.update(np.ascontiguousarray(part, dtype=np.float64).tobytes())
        h.update(b"|")
    return h.hexdigest()


def save_demos(demos: list[OriginalDemo], path: str | os.PathLike) -> None:
    """Write demos to one `.npz` atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lengths = np.array([len(d.course) for d in demos])
    arrays = dict(
        format_version=np.array(1),
        seeds=np.array([d.seed for d in demos]),
        lengths=lengths,
        courses=np.concatenate([d.course for d in demos]),
        start_pos=np.stack([d.start_pos for d in demos]),
        start_quat=np.stack([d.start_quat for d in demos]),
        lift_height=np.array([d.lift_height for d in demos]),
    )
    if all(d.grasp_state is not None for d in demos):
        arrays["grasp_states"] = np.stack([d.grasp_state for d in demos])
    with atomic_write(path, suffix=".npz") as tmp:  # np.savez would append .npz to any other
        np.savez(tmp, **arrays)


def load_demos(path: str | os.PathLike) -> list[OriginalDemo]:
    """Read demos from `.npz`. Required: `courses` (sum T, 14), `lengths`, `start_pos`,
    `start_quat`, `lift_height`; optional: `seeds`, `grasp_states`."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no original demos at {path}: generate them with "
                                f"`python -m bimanual.demos` or give the right path")
    try:
        f = np.load(path, allow_pickle=False)
        f.files  # noqa: B018  (forces the zip directory to be read)
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as err:
        raise ValueError(f"{path} is not a readable original-demo file ({err}); "
                         f"delete it and generate it again") from err
    try:
        required = ("courses", "lengths", "start_pos", "start_quat", "lift_height")
        missing = [k for k in required if k not in f]
        if missing:
            raise ValueError(f"{path} lacks the arrays {missing}; an original-demo file needs "
                             f"{list(required)}")
        lengths = f["lengths"].astype(int)
        courses = f["courses"]
        if lengths.sum() != len(courses):
            raise ValueError(f"{path}: lengths sum to {lengths.sum()} but courses has "
                             f"{len(courses)} rows")
        seeds = f["seeds"] if "seeds" in f else np.arange(len(lengths))
        states = f["grasp_states"] if "grasp_states" in f else None
        splits = np.split(courses, np.cumsum(lengths)[:-1])
        return [OriginalDemo(int(seeds[i]), splits[i], f["start_pos"][i], f["start_quat"][i],
                             float(f["lift_height"][i]), None if states is None else states[i])
                for i in range(len(lengths))]
    except (OSError, EOFError, KeyError, zipfile.BadZipFile) as err:  # zip damage surfaces as these
        raise ValueError(f"{path} is not a readable original-demo file ({err}); "
                         f"delete it and generate it again") from err
