"""Strict decoding: what a lenient JSON reader would accept and this one refuses, by kind."""

from __future__ import annotations

import json

import pytest

from schemas.codec import DecodeError, RejectKind, decode, encode
from schemas.common import Header
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.params import ParamRequest
from schemas.pilot import PilotCommand

PILOT = PilotCommand(header=Header(source="pilot", seq=3, stamp_s=1.5), surge_norm=0.5)


def pilot_dict() -> dict:
    return json.loads(encode(PILOT))


def kind_of(model, payload: bytes, max_bytes: int | None = None) -> str | None:
    result = decode(model, payload, max_bytes)
    return result.kind if isinstance(result, DecodeError) else None


@pytest.mark.parametrize(("field", "value"), [
    ("surge_norm", "1.0"),  # a string for a stick: flown as 1.0 by a lax decoder
    ("arm", "on"),  # a string for a button
    ("arm", 1),  # a number for a button
    ("disarm", "false"),
])
def test_no_coercion_of_strings_or_numbers(field, value):
    data = pilot_dict()
    data[field] = value
    assert kind_of(PilotCommand, json.dumps(data).encode()) == RejectKind.INVALID


def test_integers_are_still_numbers_and_exact_values_pass():
    data = pilot_dict()
    data["surge_norm"] = 1  # JSON has one number type: an integer is a valid float
    assert decode(PilotCommand, json.dumps(data).encode()).surge_norm == 1.0
    assert decode(PilotCommand, encode(PILOT)) == PILOT


def test_seq_must_be_an_integer():
    data = pilot_dict()
    data["header"]["seq"] = 3.0
    assert kind_of(PilotCommand, json.dumps(data).encode()) == RejectKind.INVALID


@pytest.mark.parametrize("payload", [
    b'{"header": {"source": "pilot", "session": "0123456789abcdef", "seq": 1, "stamp_s": 1},'
    b' "arm": false, "arm": true}',
    b'{"header": {"source": "pilot", "source": "intruder", "session": "0123456789abcdef",'
    b' "seq": 1, "stamp_s": 1}}',
])
def test_duplicate_keys_rejected_at_any_depth(payload):
    assert kind_of(PilotCommand, payload) == RejectKind.DUPLICATE_KEY


def test_size_limit_applies_before_parsing():
    payload = encode(PILOT)
    assert kind_of(PilotCommand, payload, max_bytes=len(payload)) is None
    assert kind_of(PilotCommand, payload, max_bytes=len(payload) - 1) == RejectKind.OVERSIZED
    assert kind_of(PilotCommand, b"[" * 100_000, max_bytes=1024) == RejectKind.OVERSIZED


@pytest.mark.parametrize("payload", [
    b"[" * 5000 + b"]" * 5000,  # nesting deeper than the parser's recursion
    b'{"header": NaN}',
    b"\xff\xfe not utf-8",
    b"",
    b"1" * 5000,  # an integer longer than Python converts
])
def test_malformed_never_raises(payload):
    assert kind_of(PilotCommand, payload) in (RejectKind.MALFORMED, RejectKind.INVALID)


def test_session_is_required_on_the_wire():
    data = pilot_dict()
    del data["header"]["session"]
    result = decode(PilotCommand, json.dumps(data).encode())
    assert isinstance(result, DecodeError) and "session" in result.reason
    data["header"]["session"] = "not-hex"
    assert kind_of(PilotCommand, json.dumps(data).encode()) == RejectKind.INVALID


def test_every_header_carries_this_process_session():
    a = Header(source="driver", seq=0, stamp_s=0.0)
    b = Header(source="pilot", seq=5, stamp_s=1.0)
    assert a.session == b.session and len(a.session) == 16


def test_motor_and_imu_and_param_payloads_are_strict_too():
    motor = json.loads(encode(MotorCommand.neutral(Header(source="controller", seq=0, stamp_s=0))))
    motor["armed"] = "true"
    assert kind_of(MotorCommand, json.dumps(motor).encode()) == RejectKind.INVALID
    imu = json.loads(encode(ImuSample(header=Header(source="driver", seq=0, stamp_s=0),
                                      gyro_rad_s=(0, 0, 0), accel_m_s2=(0, 0, -9.81))))
    imu["gyro_rad_s"] = ["0", 0, 0]
    assert kind_of(ImuSample, json.dumps(imu).encode()) == RejectKind.INVALID
    assert kind_of(ParamRequest, b'{"op": "set", "op": "get"}') == RejectKind.DUPLICATE_KEY
