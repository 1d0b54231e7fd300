"""Signed commands: the pure MAC and replay rules (schemas.signing), key files, and the bus
refusing unsigned, forged, replayed and wrongly signed commands by kind (MemoryBus: the same
checks as on Zenoh, in `_BusBase`)."""

from __future__ import annotations

import json
import secrets

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas.common import Header
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.signing import (
    REPLAY_WINDOW_S,
    SIGNATURE_BYTES,
    Proof,
    Refusal,
    Refused,
    RoleKey,
    Signer,
    SigningError,
    Verifier,
    check_header,
    signing_roles,
)
from schemas.topics import CONTROLLER_PARAMS, IMU, MOTOR_COMMAND, PILOT_COMMAND, TOPICS, Topic
from services.common.bus_signing import BusSigning, signing_for
from services.common.keys import KeyFileError, init_keys, load_keys
from services.common.memory_bus import MemoryBus

NOW = 1_766_000_000.0  # a Unix time in 2025; the rules take time as an argument
KEY = "blimp/v1/pilot/command"
GROUND = frozenset({"ground"})
LINK = bytes.fromhex("0123456789abcdef")


def key(role: str) -> RoleKey:
    return RoleKey(role, secrets.token_bytes(32))


def test_a_signature_verifies_once_and_names_its_signer():
    k = key("ground")
    signer, verifier = Signer(k, LINK), Verifier([k])
    signature = signer.sign(KEY, b"payload", NOW)
    assert len(signature) == SIGNATURE_BYTES
    proof = verifier.verify(KEY, b"payload", signature, GROUND, NOW + 0.01)
    assert proof == Proof("ground", LINK.hex(), proof.timestamp)
    again = verifier.verify(KEY, b"payload", signature, GROUND, NOW + 0.02)
    assert isinstance(again, Refused) and again.kind == Refusal.REPLAY


@settings(max_examples=300, deadline=None)
@given(payload=st.binary(min_size=1, max_size=300), data=st.data())
def test_any_changed_byte_is_refused(payload, data):
    k = key("ground")
    signature = Signer(k, LINK).sign(KEY, payload, NOW)
    which = data.draw(st.sampled_from(["payload", "signature", "key"]))
    target = {"payload": payload, "signature": signature, "key": KEY.encode()}[which]
    i = data.draw(st.integers(0, len(target) - 1))
    flip = data.draw(st.integers(1, 255))
    changed = bytearray(target)
    changed[i] ^= flip
    args = {"payload": payload, "signature": signature, "key": KEY.encode()}
    args[which] = bytes(changed)
    verdict = Verifier([k]).verify(args["key"].decode(errors="replace"), args["payload"],
                                   args["signature"], GROUND, NOW)
    assert isinstance(verdict, Refused), (which, i)
    assert verdict.kind in (Refusal.BAD_MAC, Refusal.BAD_SIGNATURE, Refusal.UNKNOWN_KEY)


def test_refusals_by_kind():
    ground, telemetry, other = key("ground"), key("telemetry"), key("ground")
    verifier = Verifier([ground, telemetry])
    v = lambda sig, roles=GROUND, t=NOW: verifier.verify(KEY, b"p", sig, roles, t)  # noqa: E731
    assert v(None).kind == Refusal.UNSIGNED
    assert v(b"").kind == Refusal.UNSIGNED
    assert v(b"x" * 10).kind == Refusal.BAD_SIGNATURE
    # another deployment's ground key: unknown here, whatever it signs
    assert v(Signer(other, LINK).sign(KEY, b"p", NOW)).kind == Refusal.UNKNOWN_KEY
    # the read-only telemetry key signs validly, but no command topic accepts it
    assert v(Signer(telemetry, LINK).sign(KEY, b"p", NOW)).kind == Refusal.WRONG_ROLE
    # a new stream older than the window is a replay of a capture; a newer one is fine
    old = Signer(ground, bytes(8)).sign(KEY, b"p", NOW - REPLAY_WINDOW_S - 1)
    assert v(old).kind == Refusal.REPLAY
    ahead = Signer(ground, bytes.fromhex("00" * 7 + "01")).sign(KEY, b"p", NOW + 3600)
    assert isinstance(v(ahead), Proof)


def test_timestamps_strictly_increase_within_a_tick_and_when_the_clock_steps_back():
    k = key("driver")
    signer, verifier = Signer(k, LINK), Verifier([k])
    roles = frozenset({"driver"})
    for t in (NOW, NOW, NOW - 5.0, NOW + 1e-7):
        assert isinstance(verifier.verify(KEY, b"p", signer.sign(KEY, b"p", t), roles, NOW),
                          Proof)


def test_streams_are_bounded_and_only_out_of_window_ones_are_forgotten():
    k = key("ground")
    verifier = Verifier([k], max_streams=2)
    links = [bytes([i]) * 8 for i in range(1, 5)]
    for link in links[:2]:
        assert isinstance(verifier.verify(KEY, b"p", Signer(k, link).sign(KEY, b"p", NOW),
                                          GROUND, NOW), Proof)
    third = Signer(k, links[2]).sign(KEY, b"p", NOW)
    assert verifier.verify(KEY, b"p", third, GROUND, NOW).kind == Refusal.TOO_MANY_STREAMS
    later = NOW + REPLAY_WINDOW_S + 1
    fourth = Signer(k, links[3]).sign(KEY, b"p", later)
    assert isinstance(verifier.verify(KEY, b"p", fourth, GROUND, later), Proof)
    assert verifier.stream_count == 2


def test_the_header_must_be_the_signers():
    proof = Proof("ground", LINK.hex(), 1)
    assert check_header(proof, "pilot", LINK.hex()) is None
    assert check_header(proof, "mavlink", LINK.hex()) is None
    assert check_header(proof, "controller", LINK.hex()).kind == Refusal.WRONG_ROLE
    assert check_header(proof, "pilot", "f" * 16).kind == Refusal.WRONG_SESSION


def test_every_command_topic_of_the_table_has_a_signing_role():
    signed = {t.name: signing_roles(t) for t in TOPICS if t.allowed_sources is not None}
    assert signed[PILOT_COMMAND.name] == GROUND  # takeover is a pilot command: the ground key
    assert signed[CONTROLLER_PARAMS.name] == GROUND
    assert signed[MOTOR_COMMAND.name] == frozenset({"controller"})
    assert signed[IMU.name] == frozenset({"driver"})
    assert all(signing_roles(t) is None for t in TOPICS if t.allowed_sources is None)
    stranger = Topic("x", "x", PilotCommand, PILOT_COMMAND.qos, None, PILOT_COMMAND.direction,
                     "x", "x", allowed_sources=frozenset({"somebody"}))
    with pytest.raises(SigningError, match="somebody"):
        signing_roles(stranger)


def test_key_files_are_private_and_never_overwritten(tmp_path):
    folder = tmp_path / "keys"
    made = init_keys(folder)
    assert sorted(p.name for p in made) == ["controller.key", "driver.key", "ground.key",
                                            "telemetry.key"]
    assert folder.stat().st_mode & 0o777 == 0o700
    assert all(p.stat().st_mode & 0o777 == 0o600 for p in made)
    before = load_keys(folder)
    assert init_keys(folder) == [] and load_keys(folder) == before
    (folder / "driver.key").chmod(0o644)
    with pytest.raises(KeyFileError, match="readable by others"):
        load_keys(folder)


def test_a_service_needs_its_own_key(tmp_path):
    init_keys(tmp_path / "k", ("ground",))
    with pytest.raises(KeyFileError, match="controller key"):
        signing_for("controller", {"BLIMP_KEYS": str(tmp_path / "k")})
    assert signing_for("controller", {}) is None  # unsigned operation, warned about
    assert signing_for("pilot", {"BLIMP_KEYS": str(tmp_path / "k")}).role == "ground"


# --- the bus ----------------------------------------------------------------------------------

def signed_pair(tmp_path, sender: str, receiver: str):
    folder = tmp_path / "keys"
    init_keys(folder)
    keys = load_keys(folder)
    hub: dict = {}
    tx, rx = MemoryBus("v1", hub), MemoryBus("v1", hub)
    tx.signing = BusSigning(keys[sender], keys)
    rx.signing = BusSigning(keys[receiver], keys)
    return tx, rx, keys


def pilot(seq: int, **kw) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", seq=seq, stamp_s=seq * 0.02), **kw)


def test_the_bus_delivers_signed_commands_and_refuses_the_rest_by_kind(tmp_path):
    tx, rx, keys = signed_pair(tmp_path, "ground", "controller")
    got: list[PilotCommand] = []
    rx.subscribe(PILOT_COMMAND, lambda m, _k: got.append(m))
    tx.publisher(PILOT_COMMAND).put(pilot(1))
    raw_key, raw_payload = tx.raw_log[-1]
    signature = tx.attachments[len(tx.raw_log) - 1]
    assert signature is not None and len(signature) == SIGNATURE_BYTES
    # an unsigned forgery, a replay of the real one, a takeover signed by the telemetry key,
    # a motor command signed by the ground key, a header claiming another session
    rx.put_raw(raw_key, pilot(2, takeover=True).model_dump_json().encode())
    rx.put_raw(raw_key, raw_payload, signature)
    tele = MemoryBus("v1", tx.hub)
    tele.signing = BusSigning(keys["telemetry"], keys)
    forged = pilot(3, takeover=True).model_dump_json().encode()
    tele.put_raw(raw_key, forged, tele.signing.signer.sign(raw_key, forged, NOW_WALL()))
    other = pilot(4).model_copy(update={"header": Header(source="pilot", session="f" * 16,
                                                         seq=4, stamp_s=0.1)})
    body = other.model_dump_json().encode()
    tx.put_raw(raw_key, body, tx.signing.signer.sign(raw_key, body, NOW_WALL()))
    assert [m.header.seq for m in got] == [1]
    kinds = rx.stats.topics[PILOT_COMMAND.name].rejected_by_kind
    assert dict(kinds) == {"unsigned": 1, "replay": 1, "wrong_role": 1, "wrong_session": 1}
    counters = rx.stats.as_counters()
    assert counters["pilot_command.rejected.unsigned"] == 1


def test_motor_commands_need_the_controller_key_and_imu_the_drivers(tmp_path):
    tx, rx, _keys = signed_pair(tmp_path, "ground", "driver")
    got: list[MotorCommand] = []
    rx.subscribe(MOTOR_COMMAND, lambda m, _k: got.append(m))
    command = MotorCommand(header=Header(source="controller", seq=1, stamp_s=0.0), armed=True,
                           throttle_norm=(0.5,) * 6)
    tx.publisher(MOTOR_COMMAND).put(command)  # the ground key cannot move a motor
    assert got == []
    assert dict(rx.stats.topics[MOTOR_COMMAND.name].rejected_by_kind) == {"wrong_role": 1}
    ctl, drv, _ = signed_pair(tmp_path / "b", "controller", "controller")
    seen: list[ImuSample] = []
    ctl.subscribe(IMU, lambda m, _k: seen.append(m))
    drv_key = load_keys(tmp_path / "b" / "keys")
    drv.signing = BusSigning(drv_key["driver"], drv_key)
    drv.publisher(IMU).put(ImuSample(header=Header(source="driver", seq=0, stamp_s=0.0),
                                     gyro_rad_s=(0.0, 0.0, 0.0), accel_m_s2=(0.0, 0.0, -9.81)))
    assert len(seen) == 1


def test_an_unsigned_bus_accepts_what_it_always_did():
    hub: dict = {}
    tx, rx = MemoryBus("v1", hub), MemoryBus("v1", hub)
    got: list[PilotCommand] = []
    rx.subscribe(PILOT_COMMAND, lambda m, _k: got.append(m))
    tx.publisher(PILOT_COMMAND).put(pilot(1))
    assert len(got) == 1 and tx.attachments[0] is None


def test_parameter_queries_need_the_ground_key(tmp_path):
    tx, rx, keys = signed_pair(tmp_path, "ground", "controller")
    calls: list[bytes | None] = []

    def handler(payload: bytes | None) -> bytes:
        calls.append(payload)
        return b'{"ok": true}'

    rx.declare_queryable(CONTROLLER_PARAMS.key("v1"), handler)
    body = json.dumps({"op": "set", "source": "ground", "values": {"x": 1}}).encode()
    assert tx.query(CONTROLLER_PARAMS.key("v1"), body) == [b'{"ok": true}']
    unsigned = MemoryBus("v1", tx.hub)
    [refused] = unsigned.query(CONTROLLER_PARAMS.key("v1"), body)
    assert json.loads(refused)["ok"] is False
    assert json.loads(refused)["error"].startswith("unsigned")
    tele = MemoryBus("v1", tx.hub)
    tele.signing = BusSigning(keys["telemetry"], keys)
    [refused] = tele.query(CONTROLLER_PARAMS.key("v1"), body)
    assert json.loads(refused)["error"].startswith("wrong_role")
    assert len(calls) == 1
    assert dict(rx.stats.topics[CONTROLLER_PARAMS.name].rejected_by_kind) == {
        "unsigned": 1, "wrong_role": 1}


def NOW_WALL() -> float:  # noqa: N802 - the bus signs on the wall clock
    import time

    return time.time()


def test_every_service_start_warns_about_unsigned_commands_and_an_insecure_link(monkeypatch,
                                                                                  caplog):
    from services.cli.common import link_warnings
    from services.common.runtime import ServiceRuntime

    monkeypatch.setenv("BLIMP_INSECURE_LINK", "1")
    warnings = link_warnings("controller", None)
    assert [w.split(":")[0] for w in warnings] == [
        "commands are NOT signed", "the radio link is INSECURE (installed with --insecure-link)"]
    assert len(link_warnings("router", None)) == 1  # a router signs nothing: only the link
    monkeypatch.delenv("BLIMP_INSECURE_LINK")
    assert link_warnings("driver", object()) == []
    runtime = ServiceRuntime(MemoryBus("v1"), "controller")
    runtime.start_warnings += warnings
    with caplog.at_level("WARNING"):
        runtime.start()
    runtime.stop.set()
    runtime.shutdown()
    assert [r.getMessage() for r in caplog.records if r.name == "controller"] == warnings


def test_the_sim_banner_says_what_unsigned_operation_allows(tmp_path):
    from services.sim import SimConfig, signing_banner

    unsigned = signing_banner(SimConfig())
    assert unsigned.startswith("commands are NOT signed")
    for allowed in ("pilot commands (arm, fly, takeover)", "motor commands", "IMU samples",
                    "parameter sets", "--secure"):
        assert allowed in unsigned, allowed
    assert signing_banner(SimConfig(keys_dir=tmp_path)).startswith("commands signed")
