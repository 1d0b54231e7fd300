"""Export: one CSV or Parquet table per message stream, columns named after the fields."""

from __future__ import annotations

import csv
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dashboards.export import export_rrd
from lab.telemetry.synthetic import attitude_at
from tests.telemetry.recorded import DURATION_S, RATE_HZ, record_session

N = int(DURATION_S * RATE_HZ) + 1


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("export") / "session.rrd"
    record_session(path, ("blimp1",))
    return path


EXPECTED = {
    ("blimp1", "imu", "gyro"): ["vehicle_time_s", "arrival_time_unix_s", "omega_x_rad_s",
                                "omega_y_rad_s", "omega_z_rad_s"],
    ("blimp1", "sim", "truth", "attitude"): ["vehicle_time_s", "arrival_time_unix_s",
                                             "pitch_rad", "roll_rad", "yaw_rad"],
    ("blimp1",): ["vehicle_time_s", "arrival_time_unix_s", "body.quaternion_x",
                  "body.quaternion_y", "body.quaternion_z", "body.quaternion_w",
                  "body.translation_x", "body.translation_y", "body.translation_z"],
}


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_writes_one_table_per_stream_with_field_columns(rrd, tmp_path, fmt):
    files = export_rrd(rrd, tmp_path, fmt)
    assert files and all(f.suffix == "." + fmt for f in files)
    by_name = {f.relative_to(tmp_path).with_suffix("").parts[1:]: f for f in files}
    for parts, columns in EXPECTED.items():
        table = _read(by_name[parts], fmt)
        assert list(table) == columns, parts
    status = _read(by_name[("blimp1", "controller", "status")], fmt)
    for column in ("vehicle_time_s", "window_phase", "flight_mode", "pitch_rad", "pitch_target_rad",
                   "step_latency_s", "events"):
        assert column in status
    assert len(status["vehicle_time_s"]) == N
    for state in ("window_phase", "flight_mode", "arming"):  # forward-filled: no blank rows
        assert all(v not in ("", None) for v in status[state]), state
    pilot = _read(by_name[("blimp1", "pilot", "command")], fmt)
    assert list(pilot)[:3] == ["pilot_time_s", "vehicle_time_s", "arrival_time_unix_s"]
    for svc in ("driver", "controller", "pilot", "telemetry"):
        assert ("blimp1", "health", svc) in by_name
    attitude = _read(by_name[("blimp1", "sim", "truth", "attitude")], fmt)
    assert len(attitude["pitch_rad"]) == N
    assert [float(v) for v in attitude["pitch_rad"]] == pytest.approx(
        [attitude_at(float(t))[1] for t in attitude["vehicle_time_s"]], abs=1e-9)


def _read(path: Path, fmt: str) -> dict[str, list[object]]:
    if fmt == "parquet":
        return pq.read_table(path).to_pydict()
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return {name: [r[i] for r in rows[1:]] for i, name in enumerate(rows[0])}


def test_export_refuses_unknown_formats_and_missing_files(rrd, tmp_path):
    with pytest.raises(ValueError, match="csv or parquet"):
        export_rrd(rrd, tmp_path, "xlsx")
    with pytest.raises(FileNotFoundError):
        export_rrd(tmp_path / "nope.rrd", tmp_path, "csv")
