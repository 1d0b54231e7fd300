"""Schemas: round trip, ranges, NaN and infinity rejected, JSON Schema export."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from schemas import (
    MESSAGE_MODELS,
    SCHEMA_VERSION,
    ArmingState,
    ControllerStatus,
    FailsafeState,
    Header,
    Heartbeat,
    ImuSample,
    Mode,
    MotorCommand,
    PilotCommand,
    ServiceState,
    StopAction,
    StopCommand,
    VehicleTruth,
    WindowPhase,
)
from schemas.codec import DecodeError, decode, encode
from services.controller.params import ControllerParams
from tests.helpers.procs import run_blimp


def header(seq: int = 0, stamp: float = 0.0) -> Header:
    return Header(source="test", seq=seq, stamp_s=stamp)


EXAMPLES = [
    PilotCommand(
        header=header(), surge_norm=0.5, yaw_norm=-1.0, arm=True, mode_request=Mode.ASSIST
    ),
    ImuSample(
        header=header(),
        gyro_rad_s=(0.0, 0.1, -0.2),
        accel_m_s2=(0.0, 0.0, -9.81),
        attitude=(1.0, 0.0, 0.0, 0.0),
    ),
    MotorCommand(header=header(), armed=True, throttle_norm=(0.1, 0.2, 0.0, 1.0, -1.0, 0.5)),
    ControllerStatus(
        header=header(),
        flight_mode=Mode.ASSIST,
        arming=ArmingState.ARMED,
        window_phase=WindowPhase.BALANCING,
        time_in_window_s=0.05,
        window_count=3,
        pitch_rad=0.01,
        pitch_target_rad=0.04,
        pitch_error_rad=-0.03,
        omega_z_rad_s=0.02,
        omega_y_rad_s=0.0,
        stabiliser_torque_n_m=0.0,
        stabiliser_u_n_m=0.003,
        balance_force_n=0.001,
        throttle_norm=(0.0,) * 6,
        saturated=False,
        failsafe=FailsafeState.OK,
    ),
    VehicleTruth(
        header=header(),
        position_m=(1.0, 2.0, -1.0),
        attitude=(1.0, 0.0, 0.0, 0.0),
        velocity_body_m_s=(0.1, 0.0, 0.0),
        rate_body_rad_s=(0.0, 0.0, 0.0),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=0.0,
        thrust_n=(0.0,) * 6,
    ),
    Heartbeat(
        header=header(),
        service="driver",
        state=ServiceState.RUNNING,
        uptime_s=1.0,
        counters={"imu.published": 3},
    ),
]


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(message):
    assert decode(type(message), encode(message)) == message


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(bad):
    with pytest.raises(ValidationError):
        ImuSample(header=header(), gyro_rad_s=(bad, 0.0, 0.0), accel_m_s2=(0.0, 0.0, -9.81))
    payload = encode(EXAMPLES[1]).replace(b"0.1", b"NaN", 1)
    assert isinstance(decode(ImuSample, payload), DecodeError)


def test_ranges_enforced():
    with pytest.raises(ValidationError):
        PilotCommand(header=header(), surge_norm=1.5)
    with pytest.raises(ValidationError):  # one-way horizontal thruster cannot reverse
        MotorCommand(header=header(), armed=True, throttle_norm=(-0.1, 0, 0, 0, 0, 0))
    with pytest.raises(ValidationError):
        ImuSample(
            header=header(),
            gyro_rad_s=(0, 0, 0),
            accel_m_s2=(0, 0, -9.81),
            attitude=(2.0, 0.0, 0.0, 0.0),
        )
    with pytest.raises(ValidationError):
        Header(source="Bad Name", seq=0, stamp_s=0.0)
    with pytest.raises(ValidationError):
        Header(source="x", seq=0, stamp_s=-1.0)


def test_unknown_fields_and_versions_rejected():
    data = json.loads(encode(EXAMPLES[0]))
    data["extra"] = 1
    assert isinstance(decode(PilotCommand, json.dumps(data).encode()), DecodeError)
    data.pop("extra")
    data["header"]["schema_version"] = 99
    reason = decode(PilotCommand, json.dumps(data).encode())
    assert isinstance(reason, DecodeError) and "schema_version" in reason.reason


def test_a_message_of_schema_version_1_is_refused_with_a_reason():
    """Version 2 split the vehicle state (arming, flight mode, failsafe): a version-1 status
    (`mode`, `armed`) or pilot command is refused, saying why, not half-read."""
    assert SCHEMA_VERSION == 2
    old_status = json.loads(encode(EXAMPLES[3]))
    old_status["header"]["schema_version"] = 1
    old_status.pop("flight_mode"), old_status.pop("arming")
    old_status.update(mode="disarmed", armed=False)
    for model, data in ((ControllerStatus, old_status), (PilotCommand, json.loads(
            encode(EXAMPLES[0])))):
        data["header"]["schema_version"] = 1
        reason = decode(model, json.dumps(data).encode())
        assert isinstance(reason, DecodeError)
        assert reason.kind == "version" and "schema_version 1" in reason.reason, reason
        assert str(SCHEMA_VERSION) in reason.reason


def test_a_stop_command_round_trips_and_its_reason_is_bounded():
    stop = StopCommand(header=header(), action=StopAction.TERMINATE, reason="GCS 255/190")
    assert decode(StopCommand, encode(stop)) == stop
    for bad in ("", "x" * 81, "bad\nline"):
        with pytest.raises(ValidationError):
            StopCommand(header=header(), action=StopAction.DISARM, reason=bad)
    data = json.loads(encode(stop))
    data["action"] = "explode"
    assert isinstance(decode(StopCommand, json.dumps(data).encode()), DecodeError)


@given(st.binary(max_size=300))
def test_decoder_never_raises_on_garbage(payload):
    for model in MESSAGE_MODELS:
        result = decode(model, payload)
        assert isinstance(result, (model, DecodeError))


@pytest.mark.timeout(60)
def test_json_schema_export(tmp_path):
    result = run_blimp("schemas", "export", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == sorted(f"{m.__name__}.schema.json"
                           for m in (*MESSAGE_MODELS, ControllerParams))
    params = json.loads((tmp_path / "out" / "ControllerParams.schema.json").read_text())
    timeout = params["$defs"]["SafetyParams"]["properties"]["pilot_timeout_s"]
    assert (timeout["unit"], timeout["changeable_while_armed"]) == ("s", False)
    imu = json.loads((tmp_path / "out" / "ImuSample.schema.json").read_text())
    assert imu["additionalProperties"] is False
    assert {"header", "gyro_rad_s", "accel_m_s2"} <= set(imu["required"])
    assert "rad/s" in imu["properties"]["gyro_rad_s"]["description"]
