"""What a LeRobot v3.0 folder's layout is made of, as plain data to compare: its files, the
keys of info.json and its feature schema, the parquet files' columns and types, the schema
metadata LeRobot reads, the stats' names and the data files' row groups."""
from __future__ import annotations

import json
from pathlib import Path

COUNTS = ("total_episodes", "total_frames", "splits")  # depend on the data, not the layout
OURS_ONLY = {"README.md", "bimanual/source.json", "bimanual/episodes.npz",
             "bimanual/start_demos.npz"}  # the card and what LeRobot does not read


def schema(path: Path) -> dict:
    import pyarrow.parquet as pq

    s = pq.read_schema(str(path))
    meta = {k.decode(): json.loads(v) for k, v in (s.metadata or {}).items()}
    out = {"columns": [(f.name, str(f.type)) for f in s]}
    if "huggingface" in meta:
        out["huggingface"] = meta["huggingface"]["info"]["features"]
    if "pandas" in meta:
        out["pandas_index"] = meta["pandas"]["index_columns"]
    return out


def layout(folder: str | Path) -> dict:
    import pyarrow.parquet as pq

    folder = Path(folder)
    files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
    info = json.loads((folder / "meta" / "info.json").read_text())
    stats = json.loads((folder / "meta" / "stats.json").read_text())
    data = sorted((folder / "data").glob("chunk-*/file-*.parquet"))
    return {
        "files": [f for f in files if f not in OURS_ONLY],
        "info": {k: v for k, v in info.items() if k not in COUNTS},
        "info_keys": list(info),
        "data": schema(data[0]),
        "tasks": schema(folder / "meta" / "tasks.parquet"),
        "episodes": schema(folder / "meta" / "episodes" / "chunk-000" / "file-000.parquet"),
        "stats": {k: sorted(v) for k, v in stats.items()},
        "row_groups_are_episodes": all(
            pq.ParquetFile(str(p)).num_row_groups == len(set(
                pq.read_table(str(p), columns=["episode_index"]).column(0).to_pylist()))
            for p in data),
    }
