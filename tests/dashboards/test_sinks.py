"""The live stream's shape: what a live viewer gets beside the full-rate file (dashboards.sinks)."""

from __future__ import annotations

import collections
import warnings
from pathlib import Path

import numpy as np
import rerun as rr

from dashboards.entities import EntityLogger
from dashboards.paths import body_path, entity_path, vehicle_path
from dashboards.sinks import _concat_sends
from lab.telemetry.synthetic import synthetic_events
from schemas.topics import CONTROLLER_STATUS, IMU, MOTOR_COMMAND, PILOT_COMMAND, SIM_TRUTH


def _chunks(data: bytes, tmp_path: Path, name: str) -> list:
    from rerun.chunk import RrdReader

    path = tmp_path / name
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return list(RrdReader(str(path)).stream().to_chunks())


def _session(tmp_path: Path, duration_s: float = 3.0) -> tuple[list, list, object]:
    file_rec = rr.RecordingStream("t", recording_id="r")
    file_mem = file_rec.memory_recording()
    live_rec = rr.RecordingStream("t", recording_id="r")
    live_mem = live_rec.memory_recording()
    clock = {"t": 1.7e9}
    logger = EntityLogger(file_rec, live_rec=live_rec, wall_clock=lambda: clock["t"])
    for t, topic, key, message in synthetic_events(duration_s):
        clock["t"] = 1.7e9 + t
        logger.log(key.split("/")[1], topic, message, arrival_s=clock["t"])
        logger.maybe_flush()
    logger.close()  # flushes and stops the live sender after it has sent what was queued
    live_sink = logger.sinks[1]
    for rec in (file_rec, live_rec):
        rec.flush()
    return (_chunks(file_mem.drain_as_bytes(), tmp_path, "file.rrd"),
            _chunks(live_mem.drain_as_bytes(), tmp_path, "live.rrd"), live_sink)


def _column(chunks: list, name: str) -> list:
    """One column of an entity's chunks (time columns as int ns), rows with no value left out."""
    import pyarrow as pa

    out = []
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if name not in batch.schema.names:
            continue
        column = batch.column(name)
        if pa.types.is_duration(column.type) or pa.types.is_timestamp(column.type):
            column = column.cast(pa.int64())
        out += [v for v in column.to_pylist() if v is not None]
    return out


def _by_entity(chunks: list) -> dict[str, list]:
    out: dict[str, list] = collections.defaultdict(list)
    for chunk in chunks:
        out[str(chunk.entity_path).lstrip("/")].append(chunk)
    return out


def test_a_plot_is_one_live_entity_with_its_series_as_instances(tmp_path):
    file_chunks, live_chunks, sink = _session(tmp_path)
    live, file = _by_entity(live_chunks), _by_entity(file_chunks)
    attitude = entity_path(IMU, "blimp1", "attitude")
    # The file keeps one entity per series; the live stream has the plot's one entity.
    assert f"{attitude}/roll" in file and f"{attitude}/roll" not in live
    data = _column(live[attitude], "Scalars:scalars")
    assert data and all(len(v) == 3 for v in data)
    # Each series keeps the name the file gives it.
    assert _column(live[attitude], "SeriesLines:names") == [
        ["roll imu rad", "pitch imu rad", "yaw imu rad"]]
    assert len(_column(live[attitude], "SeriesLines:colors")[0]) == 3
    # Thinned (LoggerOptions.live_period_s: 25 Hz of the file's 100 Hz), in vehicle-time order.
    times = _column(live[attitude], "vehicle_time")
    file_times = _column(file[f"{attitude}/roll"], "vehicle_time")
    assert len(times) == len(data) and times == sorted(times)
    assert 0.2 * len(file_times) <= len(times) <= 0.3 * len(file_times)
    for merged, members in ((MOTOR_COMMAND.key("blimp1"), 6),
                            (entity_path(PILOT_COMMAND, "blimp1", "sticks"), 4),
                            (entity_path(CONTROLLER_STATUS, "blimp1", "pitch"), 2),
                            (entity_path(SIM_TRUTH, "blimp1", "rate"), 3)):
        values = _column(live[merged], "Scalars:scalars")
        assert values and {len(v) for v in values} == {members}, merged
    assert sink.send_errors == 0 and sink.dropped == 0


def test_what_no_view_shows_stays_in_the_file(tmp_path):
    file_chunks, live_chunks, sink = _session(tmp_path)
    live, file = _by_entity(live_chunks), _by_entity(file_chunks)
    for only_in_file in (entity_path(IMU, "blimp1", "accel", "x"),
                         entity_path(SIM_TRUTH, "blimp1", "position", "n"),
                         entity_path(CONTROLLER_STATUS, "blimp1", "balance_force_n")):
        assert only_in_file in file and only_in_file not in live, only_in_file
    for kept in (entity_path(CONTROLLER_STATUS, "blimp1", "window_phase"),
                 entity_path(CONTROLLER_STATUS, "blimp1", "window_count"),
                 body_path("blimp1"), f"{body_path('blimp1')}/envelope",
                 vehicle_path("blimp1", "trail")):
        assert kept in live, kept
    assert sink.not_live > 0
    # Many fewer messages than the file's chunks, for the same session.
    assert len(live_chunks) * 4 < len(file_chunks), (len(live_chunks), len(file_chunks))


def test_state_changes_of_one_period_are_one_send_and_lose_nothing():
    from dashboards.columns import time_columns

    def send(times: list[float], states: list[str]):
        return (time_columns(("vehicle_time",), [times]),
                [rr.ComponentColumn(rr.StateChange.descriptor_state(),
                                    rr.components.TextBatch(states))])

    (indexes, columns), = _concat_sends([send([1.0, 1.2], ["idle", "balancing"]),
                                         send([1.4], ["stabilising"])])
    assert list(np.asarray(indexes[0].times).astype(np.int64)) == [1_000_000_000, 1_200_000_000,
                                                                    1_400_000_000]
    assert columns[0].component_batch.as_arrow_array().to_pylist() == [
        "idle", "balancing", "stabilising"]
