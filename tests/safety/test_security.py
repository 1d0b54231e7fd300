"""The shipped security configs with freshly generated certificates: a router process started
from deploy/zenoh/router-*.json5, clients from deploy/zenoh/client-*.json5 (paths and endpoint
made local by services.secure, nothing else changed).

Refused: no credentials, a wrong password, an untrusted certificate (either side). Access
control: an authenticated ground station cannot publish motor commands or IMU samples, and the
telemetry identity cannot publish anything; each denial is checked against a positive control
on the same link, so a test cannot pass because nothing flows at all.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from schemas.common import Header
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.topics import CONTROLLER_STATUS, HEARTBEAT, IMU, MOTOR_COMMAND, PILOT_COMMAND
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from services.secure import SecureSession, make_certs, materialise, prepare
from tests.helpers.procs import BLIMP, free_port, spawn, wait_listening

pytestmark = [pytest.mark.zenoh]
VID = "sec"


@contextmanager
def router(tmp: Path, flavour: str) -> Iterator[SecureSession]:
    session = prepare(tmp / flavour, free_port(), flavour)
    with spawn(*session.router_argv(BLIMP[0], VID)) as proc:
        wait_listening(session.port)
        yield session
        assert proc.poll() is None, "the router stayed up"


def open_client(path: Path, timeout_ms: int = 10_000) -> ZenohBus:
    settings = ZenohSettings(config_file=path,
                             extra_json5={"connect/timeout_ms": str(timeout_ms)})
    return ZenohBus(build_config(settings), VID)


def refused(path: Path) -> bool:
    return refused_settings(ZenohSettings(config_file=path,
                                          extra_json5={"connect/timeout_ms": "2000"}))


def refused_settings(settings: ZenohSettings) -> bool:
    try:
        with ZenohBus(build_config(settings), VID):
            return False
    except Exception as exc:  # zenoh raises ZError (not exported as a class)
        return type(exc).__name__ == "ZError"


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("secure")


@pytest.mark.timeout(60)
def test_userpass_router_refuses_no_credentials_and_a_wrong_password(certs):
    with router(certs, "userpass") as s:
        ground = s.client_configs["ground"]
        shipped_placeholder = materialise("client-userpass.json5", s.certs_dir, s.port,
                                          certs / "placeholder.json5")
        wrong = certs / "wrong.json5"
        wrong.write_text(ground.read_text().replace(
            s.certs_dir.joinpath("users.txt").read_text().splitlines()[1].split(":")[1],
            "0" * 32))
        assert refused_settings(ZenohSettings(
            mode="client", connect=(f"tcp/127.0.0.1:{s.port}",),
            extra_json5={"connect/timeout_ms": "2000"})), "no credentials"
        assert refused(shipped_placeholder), "the shipped placeholder password"
        assert refused(wrong), "a wrong password"
        with open_client(ground):  # the right one is let in
            pass


@pytest.mark.timeout(60)
def test_mtls_router_refuses_untrusted_or_missing_client_certificates(certs):
    other_ca = certs / "other-ca"
    make_certs(other_ca)
    with router(certs, "mtls") as s:
        ground = s.client_configs["ground"]
        foreign = certs / "foreign.json5"
        foreign.write_text(ground.read_text().replace(str(s.certs_dir), str(other_ca)))
        foreign_cert_only = certs / "foreign-cert.json5"
        foreign_cert_only.write_text(ground.read_text()
                                     .replace(f"{s.certs_dir}/ground.", f"{other_ca}/ground."))
        no_cert = materialise("client-tls.json5", s.certs_dir, s.port, certs / "nocert.json5")
        assert refused(foreign), "a client that trusts another CA does not accept the router"
        assert refused(foreign_cert_only), "a client certificate of another CA is refused"
        assert refused(no_cert), "no client certificate"
        with open_client(ground):
            pass


@pytest.mark.timeout(60)
def test_tls_router_is_refused_by_a_client_that_does_not_trust_its_ca(certs):
    other_ca = certs / "other-ca-tls"
    make_certs(other_ca)
    with router(certs, "tls") as s:
        good = s.client_configs["ground"]
        untrusting = certs / "untrusting.json5"
        untrusting.write_text(good.read_text().replace(f"{s.certs_dir}/ca.crt",
                                                       f"{other_ca}/ca.crt"))
        assert refused(untrusting)
        with open_client(good):
            pass


class Inbox:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.got: dict[str, list] = {}

    def on(self, name: str):  # noqa: ANN201
        def callback(message, _key: str) -> None:  # noqa: ANN001
            with self.lock:
                self.got.setdefault(name, []).append(message)
        return callback

    def count(self, name: str) -> int:
        with self.lock:
            return len(self.got.get(name, []))


def _header(source: str, seq: int) -> Header:
    return Header(source=source, seq=seq, stamp_s=seq * 0.01)


def put_everything(bus: ZenohBus, source: str, n: int) -> None:
    pubs = {t.name: bus.publisher(t) for t in (PILOT_COMMAND, IMU, MOTOR_COMMAND)}
    beat = bus.publisher(HEARTBEAT, service=source)
    for i in range(n):
        pubs["pilot_command"].put(PilotCommand(header=_header(source, i)))
        pubs["imu"].put(ImuSample(header=_header("driver", i), gyro_rad_s=(0, 0, 0),
                                  accel_m_s2=(0, 0, -9.81)))
        pubs["motor_command"].put(MotorCommand(header=_header("controller", i), armed=True,
                                               throttle_norm=(1.0, 1.0, 0, 0, 0, 0)))
        beat.put(Heartbeat(header=_header(source, i), service=source,
                           state=ServiceState.RUNNING, uptime_s=0))
        bus.put_raw(MOTOR_COMMAND.key(VID), b"raw")
        time.sleep(0.01)  # paced: 100 rounds/s, so the test is of the rules, not of a flood


def until(what: str, condition, timeout_s: float = 10.0) -> None:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"{what}: not within {timeout_s:g} s"
        time.sleep(0.02)


def until_subscribed(bus: ZenohBus, key: str) -> None:
    """Until a subscriber of `key` is known to `bus`'s session (zenoh's matching status)."""
    probe = bus.session.declare_publisher(key)
    until(f"a subscriber of {key}", lambda: probe.matching_status.matching)
    probe.undeclare()


def sentinel(ground: ZenohBus, heard: Inbox, seq: int) -> None:
    """One more pilot command from the ground, put after everything before it: once the vehicle
    heard it, the ground's earlier puts (the same link, in order) have arrived or never will,
    and so has anything another client sent before it to the same router, as far as a later
    message on a neighbouring link can tell."""
    expected = heard.count("pilot_command") + 1
    ground.publisher(PILOT_COMMAND).put(PilotCommand(header=_header("pilot", seq)))
    until("the ground's sentinel pilot command", lambda: heard.count("pilot_command") >= expected)


@pytest.mark.timeout(90)
def test_roles_publish_only_what_their_rules_allow(certs):
    with router(certs, "mtls") as s, open_client(s.client_configs["vehicle"]) as vehicle, \
            open_client(s.client_configs["ground"]) as ground, \
            open_client(s.client_configs["telemetry"]) as telemetry:
        heard = Inbox()  # what the vehicle hears
        for topic in (PILOT_COMMAND, IMU, MOTOR_COMMAND, HEARTBEAT):
            vehicle.subscribe(topic, heard.on(topic.name))
        watched = Inbox()  # what telemetry hears
        telemetry.subscribe(CONTROLLER_STATUS, watched.on("status"))
        telemetry.subscribe(MOTOR_COMMAND, watched.on("motor_command"))
        until_subscribed(ground, PILOT_COMMAND.key(VID))  # the vehicle's subscriptions are up
        until_subscribed(vehicle, MOTOR_COMMAND.key(VID))  # and telemetry's

        put_everything(ground, "pilot", 20)
        sentinel(ground, heard, 20)
        assert heard.count("pilot_command") == 21, "control: the ground's pilot command flows"
        assert heard.count("heartbeat") == 20, "control: the pilot's own heartbeat flows"
        assert heard.count("imu") == 0 and heard.count("motor_command") == 0
        assert vehicle.stats.topics["motor_command"].rejected == 0, "not even raw bytes arrive"

        # Control for the subscribing side: the vehicle's puts reach telemetry.
        pub = vehicle.publisher(MOTOR_COMMAND)
        for i in range(5):
            pub.put(MotorCommand.neutral(_header("controller", 100 + i)))
        until("telemetry hearing the vehicle", lambda: watched.count("motor_command") >= 5)
        assert watched.count("motor_command") == 5

        before = {name: heard.count(name) for name in
                  ("pilot_command", "imu", "motor_command", "heartbeat")}
        put_everything(telemetry, "telemetry", 20)
        # The proof that nothing came is a message sent after telemetry's that did: the ground's
        # sentinel, through the same router (not a pause that hopes long enough).
        sentinel(ground, heard, 21)
        after = {name: heard.count(name) for name in before}
        assert after == {**before, "pilot_command": before["pilot_command"] + 1}, \
            "nothing of telemetry's reached the vehicle"
        assert vehicle.stats.topics["motor_command"].rejected == 0


def test_the_three_routers_share_one_set_of_rules_and_policies():
    import json

    import zenoh

    from services.secure import DEPLOY_ZENOH

    blocks = {}
    for name in ("router-tls.json5", "router-mtls.json5", "router-userpass.json5"):
        config = zenoh.Config.from_file(str(DEPLOY_ZENOH / name))
        acl = json.loads(config.get_json("access_control"))
        assert acl["enabled"] and acl["default_permission"] == "deny"
        assert json.loads(config.get_json("scouting/multicast/enabled")) is False
        blocks[name] = (acl["rules"], acl["policies"], [s["id"] for s in acl["subjects"]])
    assert len({json.dumps(b, sort_keys=True) for b in blocks.values()}) == 1
    rules = {r["id"]: r for r in blocks["router-mtls.json5"][0]}
    telemetry = [rules[r] for p in blocks["router-mtls.json5"][1] if "telemetry" in p["subjects"]
                 for r in p["rules"]]
    assert all("put" not in r["messages"] or r["flows"] == ["egress"] for r in telemetry)
