"""Expert datasets to and from LeRobot's dataset format v3.0, with pyarrow alone.

LeRobot (`LeRobotDataset(repo_id, root=<folder>)`) reads what `write_lerobot` writes, value for
value; `import_lerobot` reads such a folder (ours, or anyone's with the same features) back in
as an expert dataset that `train.py` trains on. Neither needs LeRobot itself.

One folder per export:

    meta/info.json                 codebase_version "v3.0", fps, features (dtype, shape, names),
                                   counts, path templates
    meta/stats.json                per feature: min, max, mean, std, count, q01 q10 q50 q90 q99
    meta/tasks.parquet             the task string (pandas index `task`) and its task_index
    meta/episodes/chunk-000/file-000.parquet
                                   one row per episode: length, its rows in the data files, its
                                   own stats (stats/<feature>/<stat>)
    data/chunk-000/file-000.parquet
                                   one row per step, one row group per episode (a new file past
                                   100 MB, a new chunk past 1000 files)
    README.md                      the dataset card: task, noise level, scene, fps, license
    bimanual/source.json           the source dataset: level, scene, fingerprints, seeds, config
    bimanual/episodes.npz          what the frames cannot hold: each episode's last
                                   next-observation and its terminated/truncated flags
    bimanual/start_demos.npz       the original demos whose post-grasp states start rollouts
                                   (absent when the source had none on disk)

Features: the task's 36 observation features split in two, each once:
`observation.environment_state` (6 float32, ENV_STATE_NAMES: per arm, the pin-to-hole offsets)
and `observation.state` (30 float32, STATE_NAMES: per arm, the flange's pose relative to its
path goal and the wrist wrench), so that LeRobot's ACT and Diffusion, which need an image or an
environment state, train on it as it is; `action` (18 float32, ACT_NAMES), `next.reward`
(float32), `next.done` (bool), and LeRobot's five index features (timestamp, frame_index,
episode_index, index, task_index). A frame is the step (o_t, a_t, r_t+1, done_t+1) of the
expert dataset, so `action` is the action taken in that observation. `read_lerobot` also reads
the older layout (the 36 features as `observation.state`).

The frame rate: one control step is 9 ms (111.1 Hz) and LeRobot's `fps` is an integer, so
fps = round(1 / control period) = 111 and `timestamp` = frame_index / 111. Frame offsets (what
`delta_timestamps` turn into) are exact; a timestamp is 0.1 % later than the simulated time.

    python -m bimanual.export format=lerobot env=high_noise n=50 out=exports/high_noise_lerobot
    python -m bimanual.lerobot import exports/high_noise_lerobot --root data/imported
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np  # the only import at module level: tests/interop/make_reference.py loads
# this file alone in LeRobot's own venv (where the rest of the package is not installed)

CODEBASE_VERSION = "v3.0"  # LeRobot's dataset format written and read here
ROBOT_TYPE = "bimanual_ur5"  # two UR5 arms with parallel grippers (docs/task.md)
LICENSE = "mit"  # the project's license (LICENSE, pyproject.toml), as a Hub license id
EXTRA = "pip install -e .[lerobot]"  # what brings pyarrow in
CHUNKS_SIZE = 1000  # files per chunk folder (LeRobot's default)
DATA_FILE_MB = 100  # a data file's size before the next one starts (LeRobot's default)
VIDEO_FILE_MB = 200  # recorded in info.json (LeRobot's default); no videos are written
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
TASK = "insert the holed adapter, held by both arms, onto the four pins of the peg adapter"

ARMS = ("left", "right")  # the observation and the action are left arm first
_ROT = ("r00", "r01", "r10", "r11", "r20", "r21")  # 6-D rotation: R's first two columns, by row
_XYZ = ("x", "y", "z")
# bimanual.task's layout per arm: 6-D rotation of q_goal * q^-1, goal minus flange position,
# cube root of (pin point - hole point), EWMA of the world force and torque at the flange
OBS_NAMES = tuple(f"{arm}_{part}" for arm in ARMS for part in (
    *(f"goal_rot_{r}" for r in _ROT), *(f"goal_pos_{a}" for a in _XYZ),
    *(f"peg_{a}" for a in _XYZ), *(f"force_{a}" for a in _XYZ), *(f"torque_{a}" for a in _XYZ)))
# LeRobot's two state inputs split the 36 features, each once: the task's state (what an image
# would show: per arm, the pin-to-hole offsets) and the robot's own (per arm, the flange's pose
# relative to its path goal and the wrist wrench). LeRobot's ACT and Diffusion need an image or
# an environment state among their inputs.
ENV_STATE_NAMES = tuple(n for n in OBS_NAMES if "_peg_" in n)
STATE_NAMES = tuple(n for n in OBS_NAMES if n not in ENV_STATE_NAMES)
STATE_INDEX = np.array([OBS_NAMES.index(n) for n in STATE_NAMES])
ENV_STATE_INDEX = np.array([OBS_NAMES.index(n) for n in ENV_STATE_NAMES])
# per arm: 6-D delta rotation, then the flange velocity (m/s)
ACT_NAMES = tuple(f"{arm}_{part}" for arm in ARMS for part in (
    *(f"delta_rot_{r}" for r in _ROT), *(f"vel_{a}" for a in _XYZ)))

INDEX_FEATURES = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64",
                  "index": "int64", "task_index": "int64"}
STATS = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
SIDECAR = "bimanual"

__all__ = ["OBS_NAMES", "STATE_NAMES", "ENV_STATE_NAMES", "ACT_NAMES", "TASK", "LeRobotError",
           "features", "fps_of", "split_observation", "join_observation",
           "write_lerobot", "read_lerobot", "import_lerobot", "main"]


class LeRobotError(ValueError):
    """A LeRobot folder that cannot be written or read as asked (missing pyarrow, wrong
    features, an existing target, ...)."""


def require_pyarrow():
    """pyarrow and pyarrow.parquet, or a LeRobotError that names the extra to install."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as err:
        raise LeRobotError(f"the LeRobot format needs pyarrow ({err}); install the extra: "
                           f"{EXTRA}") from err
    return pa, pq


def split_observation(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 36) observations -> LeRobot's (observation.state, observation.environment_state)."""
    return obs[..., STATE_INDEX], obs[..., ENV_STATE_INDEX]


def join_observation(state: np.ndarray, environment_state: np.ndarray) -> np.ndarray:
    """The inverse of `split_observation`: the task's (..., 36) observations."""
    obs = np.empty((*state.shape[:-1], len(OBS_NAMES)), dtype=state.dtype)
    obs[..., STATE_INDEX], obs[..., ENV_STATE_INDEX] = state, environment_state
    return obs


def features() -> dict[str, dict]:
    """info.json's `features`: ours, then LeRobot's five index features."""
    out = {
        "observation.state": {"dtype": "float32", "shape": [len(STATE_NAMES)],
                              "names": list(STATE_NAMES)},
        "observation.environment_state": {"dtype": "float32", "shape": [len(ENV_STATE_NAMES)],
                                          "names": list(ENV_STATE_NAMES)},
        "action": {"dtype": "float32", "shape": [len(ACT_NAMES)], "names": list(ACT_NAMES)},
        "next.reward": {"dtype": "float32", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
    }
    out.update({k: {"dtype": dt, "shape": [1], "names": None} for k, dt in INDEX_FEATURES.items()})
    return out


def control_period(config: dict) -> float:
    """Seconds per control step of an env config (as a dict): physics timestep x substeps."""
    physics = config["scene"]["physics"]
    return float(physics["timestep"]) * int(physics["n_substeps"])


def fps_of(config: dict) -> int:
    """LeRobot's integer fps for an env config: the nearest integer to 1 / control period."""
    return int(round(1.0 / control_period(config)))


# ------------------------------------------------------------------------------ writing
def _stats(x: np.ndarray) -> dict[str, list]:
    """The STATS of one feature over its rows (per component), as JSON lists."""
    x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
    out = {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0),
           "count": np.array([len(x)])}
    q = np.quantile(x, list(QUANTILES.values()), axis=0)
    out.update({name: q[i] for i, name in enumerate(QUANTILES)})
    return {k: out[k].tolist() for k in STATS}


def _hf_features(feats: dict) -> dict:
    """The `huggingface` schema metadata of a data file (Hugging Face `datasets` types)."""
    out = {}
    for key, ft in feats.items():
        value = {"dtype": ft["dtype"], "_type": "Value"}
        out[key] = value if ft["shape"] == [1] else {"feature": value, "length": ft["shape"][0],
                                                     "_type": "List"}
    return out


def _frames_table(pa, cols: dict[str, np.ndarray], feats: dict):
    """One pyarrow table of frames: vectors as fixed-size lists, (1,) features as scalars."""
    arrays, fields = [], []
    for key, ft in feats.items():
        dtype = getattr(pa, ft["dtype"] if ft["dtype"] != "bool" else "bool_")()
        x = np.ascontiguousarray(cols[key])
        if ft["shape"] == [1]:
            arrays.append(pa.array(x.reshape(-1), type=dtype))
        else:
            kind = pa.list_(pa.field("element", dtype), ft["shape"][0])
            arrays.append(pa.FixedSizeListArray.from_arrays(pa.array(x.reshape(-1), type=dtype),
                                                           type=kind))
        fields.append(pa.field(key, arrays[-1].type))
    meta = {"huggingface": json.dumps({"info": {"features": _hf_features(feats)}})}
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))


def _tasks_table(pa, tasks: list[str]):
    """meta/tasks.parquet: task_index, with the task strings as the pandas index (LeRobot
    looks a frame's task up by the index's values; without the pandas metadata a reader
    would see a plain range index and report task 0 for every frame)."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                            "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                     "numpy_type": "int64", "metadata": None},
                    {"name": "task", "field_name": "task", "pandas_type": "unicode",
                     "numpy_type": "object", "metadata": None}],
        "attributes": {}, "creator": {"library": "pyarrow", "version": pa.__version__},
    }
    schema = pa.schema([pa.field("task_index", pa.int64()), pa.field("task", pa.large_string())],
                       metadata={"pandas": json.dumps(pandas_meta)})
    return pa.Table.from_arrays([pa.array(range(len(tasks)), pa.int64()),
                                 pa.array(tasks, pa.large_string())], schema=schema)


def _file_plan(lengths: list[int], row_bytes: int) -> list[tuple[int, int]]:
    """(chunk, file) of each episode: episodes fill a data file up to DATA_FILE_MB, then the
    next file starts (an episode is never split); CHUNKS_SIZE files per chunk."""
    plan, chunk, file, used = [], 0, 0, 0
    limit = DATA_FILE_MB * 1024 * 1024
    for n in lengths:
        size = n * row_bytes
        if used and used + size > limit:
            chunk, file = (chunk + 1, 0) if file == CHUNKS_SIZE - 1 else (chunk, file + 1)
            used = 0
        plan.append((chunk, file))
        used += size
    return plan


def _episode_flags(td, slices) -> tuple[np.ndarray, np.ndarray]:
    """Each episode's terminated/truncated at its last step; a flag before it is refused."""
    term = td["next", "terminated"].numpy().reshape(-1)
    trunc = td["next", "truncated"].numpy().reshape(-1)
    for sl in slices:
        if term[sl.start:sl.stop - 1].any() or trunc[sl.start:sl.stop - 1].any():
            raise LeRobotError(f"an episode (rows {sl.start}:{sl.stop}) ends before its last "
                               f"step; the dataset is damaged")
    last = [sl.stop - 1 for sl in slices]
    return term[last], trunc[last]


def _noise_text(noise: dict) -> str:
    """A noise config in one line: the action's and the observation's rpy, scale and bias."""
    if not noise:
        return "not recorded"
    a, o = noise.get("action", {}), noise.get("observation", {})
    return (f"action: rpy {a.get('rpy_deg')} deg, scale {a.get('scale')}, bias {a.get('bias')} "
            f"m/s; observation: rpy {o.get('rpy_deg')} deg, scale {o.get('scale')}, bias "
            f"{o.get('bias')}; force scale {o.get('force_scale')}, bias {o.get('force_bias')}; "
            f"torque scale {o.get('torque_scale')}, bias {o.get('torque_bias')}")


def _card(info: dict, source: dict, starts: bool) -> str:
    """README.md: a Hugging Face dataset card (YAML front matter, then the description)."""
    cfg = source.get("config") or {}
    noise = cfg.get("noise", {})
    period = control_period(cfg) if cfg else None
    fps = info["fps"]
    ep, fr = info["total_episodes"], info["total_frames"]
    rate = (f"The control period is {period * 1e3:g} ms ({1 / period:.1f} Hz); LeRobot's `fps` "
            f"is an integer, so fps = {fps} and `timestamp` = frame_index / {fps}: offsets in "
            f"frames (what `delta_timestamps` become) are exact, while a timestamp is "
            f"{abs(1 / (fps * period) - 1) * 100:.1f} % off the simulated time.") if period else ""
    state = ", ".join(STATE_NAMES[:15])
    env_state = ", ".join(ENV_STATE_NAMES[:3])
    act = ", ".join(ACT_NAMES[:9])
    lines = [
        "---",
        f"license: {LICENSE}",
        "task_categories:",
        "- robotics",
        "tags:",
        "- LeRobot",
        "- bimanual",
        "- peg-insertion",
        "- simulation",
        "- mujoco",
        "configs:",
        "- config_name: default",
        "  data_files: data/*/*.parquet",
        "---",
        "",
        f"# Bimanual peg insertion: expert demonstrations ({source.get('env')}, "
        f"{source.get('scene')} scene)",
        "",
        f"**Task:** {TASK}. Two UR5 arms in MuJoCo carry the holed adapter from a post-grasp "
        f"state onto the peg adapter; an episode ends when both pin/hole pairs are seated "
        f"(2 mm in x and y, 0.5 mm in z). The demonstrations are the bimanual benchmark's "
        f"scripted two-stage expert (path following, then insertion), successful episodes only.",
        "",
        f"- **Noise level:** `{source.get('env')}` ({_noise_text(noise)})",
        f"- **Scene variant:** `{source.get('scene')}`",
        f"- **Episodes / frames:** {ep} / {fr}",
        f"- **Frame rate:** {rate}",
        f"- **License:** MIT (the bimanual benchmark's license)",
        f"- **Source:** expert dataset fingerprint `{source.get('fingerprint')}`, code version "
        f"`{source.get('code_version')}`, split `{source.get('split')}`",
        "",
        "## Features",
        "",
        f"- `observation.state` (30, float32), the robot's own state, per arm, left first: "
        f"{state}; then the same for the right arm (the flange's rotation and position "
        f"relative to its path goal, the EWMA of the wrist's force and torque)",
        f"- `observation.environment_state` (6, float32), the task's state: {env_state}; then "
        f"the right arm's (the cube root of each arm's pin-minus-hole offset, what an image "
        f"would show of the insertion)",
        f"- together they are the benchmark's 36 observation features, each once. The split "
        f"is LeRobot's: its ACT and Diffusion need an image or an environment state among "
        f"their inputs, so they train on this dataset as it is",
        f"- `action` (18, float32), per arm, left first: {act}; then the right arm "
        f"(the action taken in that observation)",
        "- `next.reward` (float32): the reward after the action; `next.done` (bool): the "
        "episode's last step",
        "- `timestamp`, `frame_index`, `episode_index`, `index`, `task_index`: LeRobot's indices",
        "",
        "No images: the task is learned from the 36 state features.",
        "",
        "## Use",
        "",
        "```python",
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
        "ds = LeRobotDataset(\"local/bimanual\", root=\"<this folder>\",",
        f"                    delta_timestamps={{\"action\": [i / {fps} for i in range(8)]}})",
        "```",
        "",
        "Back into the benchmark (to train on it with `train.py`): "
        "`python -m bimanual.lerobot import <this folder> --root <data root>`. "
        "`bimanual/` holds what LeRobot does not read: the source dataset's description, each "
        "episode's last next-observation and end flags"
        + (", and the original demos whose post-grasp states start rollouts." if starts else
           "; the original demos were not on disk at export, so an import starts rollouts "
           "from the benchmark's default start states."),
        "",
    ]
    return "\n".join(lines)


def write_lerobot(ds, path: Path, originals: str | os.PathLike | None = None, **_) -> None:
    """Write the expert dataset `ds` (`bimanual.dataset.ExpertDataset`) into the new, empty
    folder `path` in LeRobot's v3.0 layout (see the module docstring). `originals`: the root
    of the original demos (`data/original`), whose split file becomes bimanual/start_demos.npz."""
    pa, pq = require_pyarrow()
    path = Path(path)
    td, meta = ds.data, ds.meta
    slices = ds.episode_slices()
    lengths = [sl.stop - sl.start for sl in slices]
    n_frames = int(sum(lengths))
    feats = features()
    fps = fps_of(meta["config"])
    obs = td["observation"].numpy()[:n_frames]
    state, environment_state = split_observation(obs)
    cols = {
        "observation.state": state,
        "observation.environment_state": environment_state,
        "action": td["action"].numpy()[:n_frames],
        "next.reward": td["next", "reward"].numpy().reshape(-1)[:n_frames].astype(np.float32),
        "next.done": td["next", "done"].numpy().reshape(-1)[:n_frames].astype(bool),
        "frame_index": np.concatenate([np.arange(n) for n in lengths]).astype(np.int64),
        "episode_index": np.repeat(np.arange(len(lengths)), lengths).astype(np.int64),
        "index": np.arange(n_frames, dtype=np.int64),
        "task_index": np.zeros(n_frames, dtype=np.int64),
    }
    cols["timestamp"] = (cols["frame_index"] / fps).astype(np.float32)
    for key in ("observation.state", "observation.environment_state", "action"):
        if cols[key].dtype != np.float32 or cols[key].shape[1] != feats[key]["shape"][0]:
            raise LeRobotError(f"{key} is {cols[key].dtype} {cols[key].shape[1:]}, expected "
                               f"float32 ({feats[key]['shape'][0]},)")
    terminated, truncated = _episode_flags(td, slices)
    table = _frames_table(pa, cols, feats)
    row_bytes = max(1, table.nbytes // max(n_frames, 1))
    plan = _file_plan(lengths, row_bytes)

    # data files: one row group per episode
    for target in sorted(set(plan)):
        eps = [i for i, p in enumerate(plan) if p == target]
        rel = DATA_PATH.format(chunk_index=target[0], file_index=target[1])
        (path / rel).parent.mkdir(parents=True, exist_ok=True)
        with pq.ParquetWriter(str(path / rel), table.schema, compression="snappy") as writer:
            for i in eps:
                writer.write_table(table.slice(slices[i].start, lengths[i]),
                                   row_group_size=lengths[i])

    # meta/episodes: one row per episode, its rows and its own stats
    ep_cols: dict[str, list] = {"episode_index": list(range(len(lengths))),
                                "tasks": [[TASK]] * len(lengths), "length": lengths,
                                "data/chunk_index": [p[0] for p in plan],
                                "data/file_index": [p[1] for p in plan],
                                "dataset_from_index": [sl.start for sl in slices],
                                "dataset_to_index": [sl.stop for sl in slices]}
    per_episode = [{k: _stats(cols[k][sl]) for k in feats} for sl in slices]
    for key in feats:
        for stat in STATS:
            ep_cols[f"stats/{key}/{stat}"] = [s[key][stat] for s in per_episode]
    ep_cols["meta/episodes/chunk_index"] = [0] * len(lengths)
    ep_cols["meta/episodes/file_index"] = [0] * len(lengths)
    ep_types = {"episode_index": pa.int64(), "tasks": pa.list_(pa.field("element", pa.string())),
                "length": pa.int64()}
    ep_fields = []
    for name in ep_cols:
        if name in ep_types:
            kind = ep_types[name]
        elif name.startswith("stats/"):
            inner = pa.int64() if name.endswith("/count") else pa.float64()
            kind = pa.list_(pa.field("element", inner))
        else:
            kind = pa.int64()
        ep_fields.append(pa.field(name, kind))
    ep_schema = pa.schema(ep_fields)
    ep_table = pa.Table.from_arrays([pa.array(ep_cols[f.name], type=f.type) for f in ep_schema],
                                    schema=ep_schema)
    (path / EPISODES_PATH).parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(ep_table, str(path / EPISODES_PATH), compression="snappy")
    pq.write_table(_tasks_table(pa, [TASK]), str(path / "meta" / "tasks.parquet"))

    info = {
        "codebase_version": CODEBASE_VERSION, "fps": fps, "features": feats,
        "total_episodes": len(lengths), "total_frames": n_frames, "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": VIDEO_FILE_MB, "data_path": DATA_PATH, "video_path": None,
        "robot_type": ROBOT_TYPE, "splits": {"train": f"0:{len(lengths)}"},
    }
    (path / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    (path / "meta" / "stats.json").write_text(json.dumps({k: _stats(cols[k]) for k in feats},
                                                         indent=4))

    # bimanual/: what LeRobot does not read, for an exact import
    side = path / SIDECAR
    side.mkdir()
    source = {k: meta.get(k) for k in ("env", "scene", "split", "fingerprint", "demo_fingerprint",
                                       "code_version", "seed", "imported")}
    source.update(identity=ds.identity(), demo_seeds=(meta.get("demo_seeds") or [])[:len(lengths)],
                  episode_indices=(meta.get("episode_indices") or [])[:len(lengths)],
                  control_period_s=control_period(meta["config"]), config=meta["config"])
    last = np.array([sl.stop - 1 for sl in slices])
    np.savez(side / "episodes.npz", last_next_observation=td["next", "observation"].numpy()[last],
             terminated=terminated, truncated=truncated)
    starts = _start_demos(meta, len(lengths), originals)
    if starts is not None:
        from bimanual.course import save_demos

        save_demos(starts, side / "start_demos.npz")
    source["start_demos"] = "start_demos.npz" if starts is not None else None
    (side / "source.json").write_text(json.dumps(source, indent=1))
    (path / "README.md").write_text(_card(info, source, starts is not None))


def _start_demos(meta: dict, n: int, originals) -> list | None:
    """The original demos that start the dataset's rollouts, or None when not on disk: the
    first n of its split's file (one per episode) for generated data, all of it for data that
    was itself imported (start states, not one per episode)."""
    if originals is None:
        return None
    from bimanual.course import load_demos

    tag = "imported" if meta.get("imported") else meta.get("demo_fingerprint")
    file = Path(originals) / str(tag) / f"{meta.get('split', 'train')}.npz"
    if not file.exists():
        return None
    demos = load_demos(file)
    return demos if meta.get("imported") else demos[:n] if len(demos) >= n else None


# ------------------------------------------------------------------------------ reading
def _check_feature(info: dict, key: str, want: dict) -> None:
    got = info["features"].get(key)
    if got is None:
        raise LeRobotError(f"the dataset has no feature {key!r} (it has "
                           f"{', '.join(sorted(info['features']))}); it needs "
                           f"{key} ({want['dtype']}, shape {want['shape']})")
    if got.get("dtype") != want["dtype"] or list(got.get("shape") or []) != want["shape"]:
        raise LeRobotError(f"feature {key!r} is {got.get('dtype')} {got.get('shape')}, this task "
                           f"needs {want['dtype']} {want['shape']}")
    names = got.get("names")
    if isinstance(names, dict):  # LeRobot also allows {"axes": [...]}
        names = next(iter(names.values()), None)
    if names is not None and want["names"] is not None and list(names) != want["names"]:
        first = next(i for i, (a, b) in enumerate(zip(list(names) + [None] * 99, want["names"]))
                     if a != b)
        raise LeRobotError(f"feature {key!r} names another layout: component {first} is "
                           f"{list(names)[first] if first < len(names) else None!r}, this task's "
                           f"is {want['names'][first]!r} (see bimanual.lerobot.OBS_NAMES / "
                           f"ACT_NAMES)")


def read_lerobot(path: str | os.PathLike) -> dict:
    """A LeRobot v3.0 folder with this task's features, as arrays: `info`, `tasks` (strings),
    `episodes` (per episode: observation, action, reward, done, in frame order), `source`
    and `flags` from bimanual/ when present. Raises LeRobotError naming what does not fit."""
    pa, pq = require_pyarrow()
    path = Path(path)
    info_file = path / "meta" / "info.json"
    if not info_file.exists():
        raise LeRobotError(f"no LeRobot dataset at {path} (missing meta/info.json)")
    try:
        info = json.loads(info_file.read_text())
    except json.JSONDecodeError as err:
        raise LeRobotError(f"{info_file} is not valid JSON ({err})") from err
    if info.get("codebase_version") != CODEBASE_VERSION:
        raise LeRobotError(f"{path} is LeRobot format {info.get('codebase_version')!r}; this "
                           f"reads {CODEBASE_VERSION!r} (LeRobot converts older ones)")
    want = features()
    split = "observation.environment_state" in info.get("features", {})
    if not split:  # exports before the split, or anyone's: the 36 features as one state
        want["observation.state"] = {"dtype": "float32", "shape": [len(OBS_NAMES)],
                                     "names": list(OBS_NAMES)}
    observations = ["observation.state"] + (["observation.environment_state"] if split else [])
    for key in (*observations, "action", "next.reward", "next.done", *INDEX_FEATURES):
        _check_feature(info, key, want[key])
    files = sorted((path / "data").glob("chunk-*/file-*.parquet"))
    if not files:
        raise LeRobotError(f"{path}/data holds no data files (data/chunk-*/file-*.parquet)")
    keys = [*observations, "action", "next.reward", "next.done", "frame_index",
            "episode_index", "index", "task_index"]
    try:
        table = pa.concat_tables([pq.read_table(str(f), columns=keys) for f in files])
    except (OSError, pa.ArrowException) as err:
        raise LeRobotError(f"{path}: a data file cannot be read ({err})") from err

    def column(key, dtype):
        col = table.column(key).combine_chunks()
        if pa.types.is_fixed_size_list(col.type) or pa.types.is_list(col.type):
            flat = col.flatten().to_numpy(zero_copy_only=False)
            return flat.reshape(len(col), -1).astype(dtype, copy=False)
        return col.to_numpy(zero_copy_only=False).astype(dtype, copy=False)

    order = np.argsort(column("index", np.int64), kind="stable")
    obs = column("observation.state", np.float32)[order]
    if split:
        obs = join_observation(obs, column("observation.environment_state", np.float32)[order])
    act = column("action", np.float32)[order]
    rew = column("next.reward", np.float32).reshape(-1)[order]
    done = column("next.done", bool).reshape(-1)[order]
    ep = column("episode_index", np.int64)[order]
    frame = column("frame_index", np.int64)[order]
    if len(obs) != int(info.get("total_frames", len(obs))):
        raise LeRobotError(f"{path}: {len(obs)} frames in data/, meta/info.json says "
                           f"{info.get('total_frames')}")
    starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
    if len(set(ep[starts].tolist())) != len(starts):
        raise LeRobotError(f"{path}: an episode's frames are not contiguous in `index`")
    bounds = list(zip(starts, np.r_[starts[1:], len(ep)]))
    for a, b in bounds:
        if not np.array_equal(frame[a:b], np.arange(b - a)):
            raise LeRobotError(f"{path}: episode {ep[a]}'s frame_index is not 0..{b - a - 1}")
    if not (np.isfinite(obs).all() and np.isfinite(act).all() and np.isfinite(rew).all()):
        raise LeRobotError(f"{path}: the observation, action or next.reward holds NaN or inf")
    tasks = pq.read_table(str(path / "meta" / "tasks.parquet")).column("task").to_pylist() \
        if (path / "meta" / "tasks.parquet").exists() else []
    out = {"info": info, "tasks": tasks, "episode_index": [int(ep[a]) for a, _ in bounds],
           "episodes": [dict(observation=obs[a:b], action=act[a:b], reward=rew[a:b],
                             done=done[a:b]) for a, b in bounds],
           "source": None, "flags": None}
    side = path / SIDECAR
    if (side / "source.json").exists():
        out["source"] = json.loads((side / "source.json").read_text())
    if (side / "episodes.npz").exists():
        with np.load(side / "episodes.npz") as f:
            flags = {k: f[k] for k in f.files}
        if len(flags["terminated"]) != len(bounds):
            raise LeRobotError(f"{side}/episodes.npz describes {len(flags['terminated'])} "
                               f"episodes, data/ holds {len(bounds)}")
        out["flags"] = flags
    return out


def _episodes_for_dataset(read: dict) -> list[dict]:
    """The per-episode arrays `bimanual.dataset.write_dataset` takes. next_observation is the
    following frame's observation; at an episode's last step it is the exported one
    (bimanual/episodes.npz) or, for data from elsewhere, the last observation repeated. The
    end flags: ours when present, else terminated = next.done."""
    flags = read["flags"]
    out = []
    for i, e in enumerate(read["episodes"]):
        n = len(e["action"])
        last = flags["last_next_observation"][i] if flags is not None else e["observation"][-1]
        term = e["done"].copy()
        trunc = np.zeros(n, dtype=bool)
        if flags is not None:
            term[:], term[-1] = False, bool(flags["terminated"][i])
            trunc[-1] = bool(flags["truncated"][i])
        out.append(dict(observation=e["observation"], action=e["action"],
                        next_observation=np.concatenate([e["observation"][1:], last[None]]),
                        reward=e["reward"], terminated=term, truncated=trunc))
    return out


def import_lerobot(src: str | os.PathLike, env: str | None = None, scene: str | None = None,
                   root: str | os.PathLike = "data/datasets",
                   originals: str | os.PathLike = "data/original", overwrite: bool = False,
                   progress: bool = True) -> Path:
    """Read the LeRobot folder `src` in as the training split of (env, scene) under `root`,
    marked imported (meta `imported`: true, `source`: where it came from), its start states
    written to `<originals>/imported/train.npz` (where train.py looks for an imported
    dataset's). `env`/`scene` default to the level and scene recorded by our export; data
    from elsewhere must name its level. Returns the dataset folder."""
    import dataclasses

    from bimanual.config import env_levels, load_env_config
    from bimanual.course import load_demos, save_demos
    from bimanual.dataset import code_version, dataset_dir, write_dataset
    from bimanual.demos import config_fingerprint, default_start_demos
    from bimanual.files import atomic_dir

    src = Path(src)
    read = read_lerobot(src)
    source = read["source"] or {}
    for key, given in (("env", env), ("scene", scene)):
        if given and source.get(key) and source[key] != given:
            raise LeRobotError(f"{src} was exported from {key}={source[key]}; importing it as "
                               f"{key}={given} would mislabel it (leave {key} out)")
    env = env or source.get("env")
    scene = scene or source.get("scene") or "reference"
    if not env:
        raise LeRobotError(f"{src} does not say which noise level it was recorded at; give "
                           f"--env ({', '.join(env_levels())})")
    cfg = load_env_config(env, scene=scene)
    fp = config_fingerprint(cfg, with_noise=True)
    if source.get("fingerprint") and source["fingerprint"] != fp:
        raise LeRobotError(f"{src} was made with another scene/controller/task/expert config "
                           f"(fingerprint {source['fingerprint']}, this code's {env}/{scene} is "
                           f"{fp}); export it again with this code, or import it with the code "
                           f"version it names ({source.get('code_version')})")
    folder = dataset_dir(root, env, "train", scene)
    starts_file = Path(originals) / "imported" / "train.npz"
    for target in (folder, starts_file):
        if target.exists() and not overwrite:
            raise LeRobotError(f"{target} already exists; pass --overwrite to replace it, or "
                               f"import into another --root/--originals")
    episodes = _episodes_for_dataset(read)
    n = len(episodes)
    side = src / SIDECAR / "start_demos.npz"
    starts = load_demos(side) if side.exists() else default_start_demos(cfg, progress=progress)
    info_sha = hashlib.sha256((src / "meta" / "info.json").read_bytes()).hexdigest()
    lengths = [len(e["action"]) for e in episodes]
    returns = [float(np.sum(e["reward"], dtype=np.float64)) for e in episodes]
    summary = {"env": env, "scene": scene, "split": "train", "episodes": n,
               "imported_from": str(src.resolve()), "format": f"lerobot {CODEBASE_VERSION}",
               "return_mean": float(np.mean(returns)), "length_mean": float(np.mean(lengths)),
               "length_min": int(min(lengths)), "length_max": int(max(lengths))}
    meta = {
        "env": env, "scene": scene, "split": "train", "fingerprint": fp,
        "demo_fingerprint": config_fingerprint(cfg), "config": dataclasses.asdict(cfg),
        "seed": source.get("seed"),
        "demo_seeds": source.get("demo_seeds") if len(source.get("demo_seeds") or []) == n
        else [-1] * n,
        "episode_indices": list(range(n)), "imported": True,
        "source": {"format": "lerobot", "codebase_version": CODEBASE_VERSION,
                   "path": str(src.resolve()), "info_sha256": info_sha,
                   "fps": read["info"].get("fps"), "tasks": read["tasks"],
                   "episode_index": read["episode_index"],
                   "exported_from": {k: source.get(k) for k in ("fingerprint", "identity",
                                                                "code_version", "split")}
                   if source else None,
                   "start_demos": "bimanual/start_demos.npz" if side.exists()
                   else f"the default start states ({len(starts)})"},
        "lengths": lengths, "returns": returns, "code_version": code_version(),
        "summary": summary,
    }
    # the start states first, as generation does: a dataset that exists has its start states
    starts_file.parent.mkdir(parents=True, exist_ok=True)
    save_demos(list(starts), starts_file)
    folder.parent.mkdir(parents=True, exist_ok=True)
    extra = {"summary.json": json.dumps(summary, indent=1)}
    if folder.exists():  # overwrite: the new folder is swapped in whole
        with atomic_dir(folder, replace=True) as tmp:
            tmp.rmdir()
            write_dataset(tmp, episodes, meta, extra_files=extra)
    else:
        write_dataset(folder, episodes, meta, extra_files=extra)
    return folder


def main(argv=None) -> None:
    """`python -m bimanual.lerobot import <folder> [--env LEVEL --scene VARIANT --root DIR
    --originals DIR --overwrite]`: a LeRobot v3.0 dataset in as an expert dataset."""
    from bimanual import cli

    p = cli.ArgParser(prog="python -m bimanual.lerobot",
                      description="Read a LeRobot v3.0 dataset of this task in as an expert "
                                  "dataset (train.py trains on it: data.root=<root>). Export "
                                  "with `python -m bimanual.export format=lerobot ...`.")
    sub = p.add_subparsers(dest="command", required=True)
    imp = sub.add_parser("import", help="import a LeRobot folder as the training split")
    imp.add_argument("folder", help="the LeRobot dataset folder (meta/info.json inside)")
    imp.add_argument("--env", help="noise level it was recorded at (default: what our export "
                                   "recorded; required for data from elsewhere)")
    imp.add_argument("--scene", help="scene variant (default: recorded, else reference)")
    imp.add_argument("--root", default="data/datasets", help="datasets root (train.py's data.root)")
    imp.add_argument("--originals", default="data/original",
                     help="original demos root (train.py's data.originals)")
    imp.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    a = p.parse_args(argv)
    try:
        folder = import_lerobot(a.folder, a.env, a.scene, a.root, a.originals, a.overwrite)
    except (ValueError, OSError) as err:  # LeRobotError, DatasetError, a bad level or scene
        cli.fail(str(err))
    meta = json.loads((folder / "meta.json").read_text())
    print(f"imported {meta['n_episodes']} episodes ({meta['n_transitions']} steps) into {folder}; "
          f"train on them: python train.py env={meta['env']} scene={meta['scene']} "
          f"demos={meta['n_episodes']} data.root={a.root} data.originals={a.originals}",
          file=sys.stdout)


if __name__ == "__main__":
    main()
