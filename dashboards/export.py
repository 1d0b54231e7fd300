"""Reading recordings back: tables per message stream (CSV or Parquet) and typed series for tests.

Uses Rerun's own reader (`rerun.chunk.RrdReader`) and, for the tables, its DataFusion dataframe
view. One table per entity group: the entities under one parent path, which the logging map of
`dashboards.entities` fills from one message stream (so `blimp/<id>/imu/gyro` becomes a table
with columns omega_x, omega_y, omega_z). Time columns are seconds: `vehicle_time_s`,
`pilot_time_s` (durations) and `arrival_time_unix_s`. Static geometry and multi-instance
components (trail, arrows, bar charts) are left out of the tables.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import Chunk, ChunkStore, RrdReader

from dashboards.entities import ARRIVAL_TIME, PILOT_TIME, VEHICLE_TIME

INDEX_PRIORITY = (PILOT_TIME, VEHICLE_TIME, ARRIVAL_TIME)
"""The index of a table: the message's own stamp when every row has one, else arrival."""
TIME_COLUMN_NAMES = {VEHICLE_TIME: "vehicle_time_s", PILOT_TIME: "pilot_time_s",
                     ARRIVAL_TIME: "arrival_time_unix_s"}
_PRIMARY = {"Scalars:scalars", "StateChange:state", "TextLog:text", "TextDocument:text"}
_VECTOR_AXES = {"rerun.components.Translation3D": ("x", "y", "z"),
                "rerun.components.RotationQuat": ("x", "y", "z", "w")}
_VECTOR_UNITS = {"rerun.components.Translation3D": "_m",  # the body frame in the world, m
                 "rerun.components.RotationQuat": "_norm"}  # a unit quaternion: dimensionless
_AXIS_ORDER = ("n", "e", "d", "u", "v", "w", "x", "y", "z", "roll", "pitch", "yaw",
               "omega_x", "omega_y", "omega_z")
"""Columns of one group in the order the axes are read (north, east, down; roll, pitch, yaw),
not alphabetically (d, e, n)."""
_CONTROL = {"rerun.controls.RowId"}


def _norm(entity: str) -> str:
    return entity if entity.startswith("/") else "/" + entity


def load_chunks(path: str | Path) -> list[Chunk]:
    """Every chunk of the first recording in the file (entity paths have a leading slash).

    Telemetry writes files without a footer (see `dashboards.recording`); the reader then scans
    the whole file, which is what a full read does anyway, so its warning about that is muted.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        return list(RrdReader(str(path)).stream().to_chunks())


@dataclass
class EntityInfo:
    """What one entity holds: timelines every temporal chunk has, and its components."""

    timelines: set[str] | None = None
    components: dict[str, str] = field(default_factory=dict)  # component -> component type
    temporal: bool = False


def entity_index(chunks: Iterable[Chunk]) -> dict[str, EntityInfo]:
    out: dict[str, EntityInfo] = defaultdict(EntityInfo)
    for chunk in chunks:
        entity = chunk.entity_path
        if entity.startswith("/__"):
            continue
        info = out[entity]
        if chunk.is_static:
            continue
        info.temporal = True
        names = set(chunk.timeline_names)
        info.timelines = names if info.timelines is None else info.timelines & names
        for f in chunk.to_record_batch().schema:
            meta = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
            if meta.get("rerun:kind") == "data":
                info.components[meta.get("rerun:component", f.name)] = meta.get(
                    "rerun:component_type", "")
    return dict(out)


# --- Typed reads (tests, analysis) ---------------------------------------------------------------

def _seconds(array: pa.Array | pa.ChunkedArray) -> np.ndarray:
    nanos = pc.cast(array, pa.int64()).to_numpy(zero_copy_only=False)
    return np.asarray(nanos, dtype=np.float64) / 1e9


def read_component(source: str | Path | list[Chunk], entity: str, component: str,
                   timeline: str = VEHICLE_TIME) -> tuple[np.ndarray, list[Any]]:
    """(times s sorted, values) of one component of one entity on one timeline.

    `source` is a file or chunks from `load_chunks` (to read many entities from one load).
    Values are python objects (a list per row, as Rerun stores a batch per row).
    """
    chunks = load_chunks(source) if isinstance(source, str | Path) else source
    entity = _norm(entity)
    times: list[np.ndarray] = []
    values: list[Any] = []
    for chunk in chunks:
        if chunk.entity_path != entity or chunk.is_static or timeline not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        column = batch.column(component)
        keep = pc.is_valid(column)
        times.append(_seconds(pc.filter(batch.column(timeline), keep)))
        values += pc.filter(column, keep).to_pylist()
    if not times:
        return np.zeros(0), []
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def read_scalars(source: str | Path | list[Chunk], entity: str,
                 timeline: str = VEHICLE_TIME) -> tuple[np.ndarray, np.ndarray]:
    """(times s, values) of a Scalars entity such as `blimp/<id>/imu/gyro/omega_z`."""
    t, rows = read_component(source, entity, "Scalars:scalars", timeline)
    return t, np.asarray([r[0] for r in rows], dtype=np.float64)


def read_states(source: str | Path | list[Chunk], entity: str,
                timeline: str = VEHICLE_TIME) -> list[tuple[float, str]]:
    """[(time s, state)] of a StateChange entity such as `.../controller/status/window_phase`."""
    t, rows = read_component(source, entity, "StateChange:state", timeline)
    return [(float(ti), r[0] if r else "") for ti, r in zip(t, rows, strict=True)]


def read_texts(source: str | Path | list[Chunk], entity: str,
               timeline: str = ARRIVAL_TIME) -> list[tuple[float, str]]:
    t, rows = read_component(source, entity, "TextLog:text", timeline)
    return [(float(ti), r[0]) for ti, r in zip(t, rows, strict=True)]


def read_transforms(source: str | Path | list[Chunk], entity: str, timeline: str = VEHICLE_TIME
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times s, translations (n, 3), quaternions (n, 4) in Rerun's x, y, z, w order).

    One row per logged rotation, sorted by time; translation is NaN on rows that had none
    (attitude-only poses from the IMU).
    """
    chunks = load_chunks(source) if isinstance(source, str | Path) else source
    entity = _norm(entity)
    times: list[np.ndarray] = []
    trans: list[np.ndarray] = []
    quats: list[np.ndarray] = []
    for chunk in chunks:
        if chunk.entity_path != entity or chunk.is_static or timeline not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        if "Transform3D:quaternion" not in batch.schema.names:
            continue
        q = batch.column("Transform3D:quaternion")
        keep = pc.is_valid(q)
        times.append(_seconds(pc.filter(batch.column(timeline), keep)))
        quats.append(np.asarray([r[0] for r in pc.filter(q, keep).to_pylist()], dtype=float))
        n = len(times[-1])
        if "Transform3D:translation" in batch.schema.names:
            rows = pc.filter(batch.column("Transform3D:translation"), keep).to_pylist()
            trans.append(np.asarray([r[0] if r else (np.nan,) * 3 for r in rows], dtype=float))
        else:
            trans.append(np.full((n, 3), np.nan))
    if not times:
        return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4))
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return (t[order], np.concatenate(trans).reshape(-1, 3)[order],
            np.concatenate(quats).reshape(-1, 4)[order])


def entities(source: str | Path | list[Chunk]) -> list[str]:
    """Every entity path in a recording (leading slash)."""
    chunks = load_chunks(source) if isinstance(source, str | Path) else source
    return sorted(entity_index(chunks))


# --- Tables --------------------------------------------------------------------------------------

def entity_groups(index: dict[str, EntityInfo]) -> dict[str, list[str]]:
    """Parent path -> its temporal child entities that have a tabular component."""
    groups: dict[str, list[str]] = defaultdict(list)
    for entity, info in sorted(index.items()):
        if not info.temporal or not _tabular_components(info):
            continue
        parent = entity.rsplit("/", 1)[0] or "/"
        groups[parent].append(entity)
    return dict(groups)


def _tabular_components(info: EntityInfo) -> list[str]:
    return [c for c, ctype in info.components.items()
            if c in _PRIMARY or ctype in _VECTOR_AXES or c.startswith("TextLog:")]


def _group_index(index: dict[str, EntityInfo], members: list[str]) -> str | None:
    common: set[str] | None = None
    for entity in members:
        names = index[entity].timelines or set()
        common = names if common is None else common & names
    for name in INDEX_PRIORITY:
        if common and name in common:
            return name
    return None


def _flat_columns(table: pa.Table, index: dict[str, EntityInfo], parent: str
                  ) -> list[tuple[str, pa.ChunkedArray]]:
    out: list[tuple[str, pa.ChunkedArray]] = []
    for name in (PILOT_TIME, VEHICLE_TIME, ARRIVAL_TIME):
        if name in table.column_names and table.column(name).null_count < table.num_rows:
            nanos = pc.cast(pc.cast(table.column(name), pa.int64()), pa.float64(), safe=False)
            out.append((TIME_COLUMN_NAMES[name], pc.divide(nanos, 1e9)))
    for f in table.schema:
        if ":" not in f.name:
            continue
        meta = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        if meta.get("rerun:is_static") == "true" or meta.get("rerun:kind") != "data":
            continue
        entity = meta.get("rerun:entity_path", f.name.split(":", 1)[0])
        component = meta.get("rerun:component", f.name.split(":", 1)[1])
        ctype = meta.get("rerun:component_type", "")
        if entity not in index or component not in _tabular_components(index[entity]):
            continue
        leaf = entity[len(parent):].strip("/") if parent != "/" else entity.strip("/")
        column = table.column(f.name)
        if column.null_count == table.num_rows:
            continue
        first = pc.list_element(column, 0)
        if ctype in _VECTOR_AXES:
            for k, axis in enumerate(_VECTOR_AXES[ctype]):
                field_name = component.split(":", 1)[1]
                out.append((f"{leaf}.{field_name}_{axis}{_VECTOR_UNITS[ctype]}",
                            pc.cast(pc.list_element(first, k), pa.float64())))
        elif component in _PRIMARY:
            out.append((leaf, first))
        else:
            out.append((f"{leaf}.{component.split(':', 1)[1]}", first))
    return out


# Units of the columns whose field name does not carry one, by the group's path ending.
_GROUP_UNITS: dict[tuple[str, ...], str] = {
    ("imu", "gyro"): "rad_s", ("imu", "accel"): "m_s2", ("imu", "attitude"): "rad",
    ("truth", "attitude"): "rad", ("truth", "position"): "m", ("truth", "velocity"): "m_s",
    ("truth", "rate"): "rad_s", ("truth", "thrust"): "n", ("motors", "command"): "norm",
    ("pilot", "command"): "norm", ("telemetry", "rate_hz"): "hz",
}
_UNIT_SUFFIXES = ("_s", "_rad", "_rad_s", "_n", "_n_m", "_norm", "_m", "_m_s", "_hz", "_unix_s")
_UNITLESS = {"window_count": "_count", "saturated": "_bool", "arm": "_bool", "disarm": "_bool",
             "window_opened": "_rad", "uptime_s": ""}


def with_unit(column: str, parent: str) -> str:
    """`pitch` under .../truth/attitude -> `pitch_rad`; names that say their unit, states and
    events stay as they are (a state has no unit: its values are names)."""
    if column.endswith((*_UNIT_SUFFIXES, "_count")) or "." in column or column in (
            "events", "state", "flight_mode", "window_phase", "failsafe", "arming", "armed",
            "mode_request"):
        return column
    leaf = column.rsplit("/", 1)[-1]
    if leaf in _UNITLESS:
        return column + _UNITLESS[leaf]
    parts = tuple(parent.strip("/").split("/"))
    for ending, unit in _GROUP_UNITS.items():
        if parts[-len(ending):] == ending:
            return f"{column}_{unit}"
    if "counters" in parts or column.startswith("counters/"):
        return column + "_count"
    return column


def group_table(store: ChunkStore, index: dict[str, EntityInfo], parent: str,
                members: list[str]) -> pa.Table | None:
    """One flat table (time columns in seconds, one column per field, a unit in every numeric
    header) of an entity group, with state columns forward-filled on the sample grid (a state
    holds until it changes, so every row says the mode, arming and window phase it was in)."""
    timeline = _group_index(index, members)
    if timeline is None:
        return None
    table = store.reader(timeline, contents=members).to_arrow_table()
    if table.num_rows == 0:
        return None
    columns = _flat_columns(table, index, parent)
    if not any(not name.endswith("_s") for name, _ in columns):
        return None
    states = {_leaf(e, parent) for e in members
              if "StateChange:state" in index.get(e, EntityInfo()).components}
    out: dict[str, pa.ChunkedArray] = {}
    for name, column in sorted(columns, key=lambda item: _axis_rank(item[0])):
        if name in states:
            column = pc.fill_null_forward(column)
        out[with_unit(name, parent)] = column
        if name == "arming" and pa.types.is_string(column.type):
            # the arming lane's names beside, as the boolean a table of flight data wants
            out["armed"] = pc.equal(column, "armed")
    return pa.table(out)


def _axis_rank(name: str) -> int:
    """Time columns first, then the axes in _AXIS_ORDER, then the rest as they came (the sort
    is stable)."""
    if name in TIME_COLUMN_NAMES.values():
        return -1
    return _AXIS_ORDER.index(name) if name in _AXIS_ORDER else len(_AXIS_ORDER)


def _leaf(entity: str, parent: str) -> str:
    return entity[len(parent):].strip("/") if parent != "/" else entity.strip("/")


def export_rrd(path: str | Path, out_dir: str | Path, fmt: str = "csv") -> list[Path]:
    """Write one table per entity group of the recording at `path`; returns the files written.

    Files mirror entity paths: `<out_dir>/blimp/<id>/imu/gyro.csv` (or `.parquet`).
    """
    if fmt not in ("csv", "parquet"):
        raise ValueError(f"format {fmt!r}: use csv or parquet")
    source = Path(path)
    if not source.is_file():
        raise FileNotFoundError(f"{source}: no such recording")
    chunks = load_chunks(source)
    index = entity_index(chunks)
    store = ChunkStore.from_chunks(chunks)
    written: list[Path] = []
    out_root = Path(out_dir)
    for parent, members in sorted(entity_groups(index).items()):
        table = group_table(store, index, parent, members)
        if table is None:
            continue
        parts = parent.strip("/").split("/") if parent != "/" else ["root"]
        target = out_root.joinpath(*parts[:-1]) / f"{parts[-1]}.{fmt}"
        target.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "csv":
            import pyarrow.csv as pacsv

            pacsv.write_csv(table, target)
        else:
            import pyarrow.parquet as pq

            pq.write_table(table, target)
        written.append(target)
    return written
