"""Column batching: rows of one message stream buffered and sent as Rerun columns.

`rr.log` costs ~40-100 us per call, too much for 200 Hz IMU + 200 Hz status of several vehicles,
so rows are buffered per stream and sent with `send_columns` (one call per entity per flush,
whatever the number of rows). A stream can also give a thinned copy of its rows (at most one
per `period_s` of its first timeline) for a live viewer that cannot take the full rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from dashboards.paths import ARRIVAL_TIME

Times = tuple[tuple[str, float], ...]
"""((timeline, value), ...): duration timelines in s, ARRIVAL_TIME in s since the Unix epoch."""


def time_columns(timelines: tuple[str, ...], columns: list[list[float]]) -> list[rr.TimeColumn]:
    out = []
    for name, values in zip(timelines, columns, strict=True):
        # Round to whole nanoseconds (a plain cast truncates 2.11 s to 2.109999999 s).
        nanos = np.rint(np.asarray(values, dtype=np.float64) * 1e9).astype(np.int64)
        if name == ARRIVAL_TIME:
            out.append(rr.TimeColumn(name, timestamp=nanos.astype("datetime64[ns]")))
        else:
            out.append(rr.TimeColumn(name, duration=nanos.astype("timedelta64[ns]")))
    return out


def thin(times: list[float], period_s: float, last_s: float) -> tuple[list[int], float]:
    """Indexes of the rows to keep so that kept rows are >= period_s apart (after last_s)."""
    keep: list[int] = []
    for i, t in enumerate(times):
        if t >= last_s + period_s or t < last_s - 1.0:  # a clock that restarted: start again
            keep.append(i)
            last_s = t
    return keep, last_s


@dataclass
class ScalarStream:
    """Rows of one message stream: the same entities and timelines in every row."""

    entities: tuple[str, ...]
    timelines: tuple[str, ...]
    times: list[list[float]] = field(default_factory=list)
    rows: list[tuple[float, ...]] = field(default_factory=list)
    last_thin_s: float = float("-inf")

    def __post_init__(self) -> None:
        self.times = [[] for _ in self.timelines]

    def append(self, times: Times, values: tuple[float, ...]) -> None:
        for column, (_, value) in zip(self.times, times, strict=True):
            column.append(value)
        self.rows.append(values)

    def take(self, thin_period_s: float | None = None
             ) -> tuple[list[tuple[str, list[rr.TimeColumn], list[rr.ComponentColumn]]], list[
                 tuple[str, list[rr.TimeColumn], list[rr.ComponentColumn]]]]:
        """(full sends, thinned sends): per entity (entity, indexes, columns); then clears."""
        if not self.rows:
            return [], []
        full = self._sends(list(range(len(self.rows))))
        thinned = []
        if thin_period_s is not None:
            keep, self.last_thin_s = thin(self.times[0], thin_period_s, self.last_thin_s)
            thinned = self._sends(keep) if keep else []
        self.rows.clear()
        for column in self.times:
            column.clear()
        return full, thinned

    def _sends(self, keep: list[int]) -> list[tuple[str, list[rr.TimeColumn], list[Any]]]:
        indexes = time_columns(self.timelines, [[c[i] for i in keep] for c in self.times])
        values = np.asarray(self.rows, dtype=np.float64)[keep]
        descriptor = rr.Scalars.descriptor_scalars()
        return [(entity, indexes, [rr.ComponentColumn(
            descriptor, rr.components.ScalarBatch(np.ascontiguousarray(values[:, i])))])
            for i, entity in enumerate(self.entities)]


@dataclass
class EventStream:
    """Sparse rows of one entity (state changes, text events, poses)."""

    timelines: tuple[str, ...]
    times: list[list[float]] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.times = [[] for _ in self.timelines]

    def append(self, times: Times, value: Any) -> None:
        for column, (_, t) in zip(self.times, times, strict=True):
            column.append(t)
        self.values.append(value)

    def take(self) -> tuple[list[rr.TimeColumn], list[Any]] | None:
        if not self.values:
            return None
        indexes = time_columns(self.timelines, self.times)
        values = list(self.values)
        self.values.clear()
        for column in self.times:
            column.clear()
        return indexes, values


def columns_of(archetype: Any) -> list[rr.ComponentColumn]:
    """One-row component columns of an archetype instance, for send_columns."""
    columns = []
    for batch in archetype.as_component_batches():
        arrow = batch.as_arrow_array()
        columns.append(rr.ComponentColumn(batch.component_descriptor(), batch,
                                          lengths=[len(arrow)]))
    return columns
