"""The systemd notification protocol: READY, the watchdog fed from the heartbeat loop, STOPPING."""

from __future__ import annotations

import socket
import time
from contextlib import suppress

import pytest

from services.common.memory_bus import MemoryBus
from services.common.runtime import ServiceRuntime
from services.common.sdnotify import sd_notify


@pytest.fixture
def notify_socket(tmp_path, monkeypatch):
    path = tmp_path / "notify"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(3.0)
    monkeypatch.setenv("NOTIFY_SOCKET", str(path))
    yield sock
    sock.close()


def test_no_socket_is_a_no_op(monkeypatch):
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    assert sd_notify("READY=1") is False


def test_stale_socket_is_not_an_error(monkeypatch, tmp_path):
    monkeypatch.setenv("NOTIFY_SOCKET", str(tmp_path / "gone"))
    assert sd_notify("WATCHDOG=1") is False


def test_abstract_socket_name(monkeypatch):
    name = f"blimp-test-{time.monotonic_ns()}"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind("\0" + name)
        sock.settimeout(2.0)
        monkeypatch.setenv("NOTIFY_SOCKET", "@" + name)
        assert sd_notify("READY=1")
        assert sock.recv(64) == b"READY=1"


@pytest.mark.timeout(20)
def test_runtime_says_ready_feeds_the_watchdog_and_says_stopping(notify_socket):
    with MemoryBus("sd") as bus:
        runtime = ServiceRuntime(bus, "driver", heartbeat_period_s=0.05)
        runtime.start()
        got = [notify_socket.recv(64) for _ in range(4)]
        runtime.shutdown(grace_s=0.0)
    assert got[0] == b"READY=1"
    assert got[1:] == [b"WATCHDOG=1"] * 3
    rest = []
    with pytest.raises(TimeoutError):
        notify_socket.settimeout(0.3)
        while True:
            rest.append(notify_socket.recv(64))
    assert b"STOPPING=1" in rest


@pytest.mark.timeout(20)
def test_watchdog_not_fed_when_heartbeats_fail(notify_socket):
    with MemoryBus("sd") as bus:
        runtime = ServiceRuntime(bus, "driver", heartbeat_period_s=0.05)
        runtime.start()
        assert notify_socket.recv(64) == b"READY=1"

        def broken() -> None:
            raise RuntimeError("bus down")

        runtime.publish_heartbeat = broken  # type: ignore[method-assign]
        time.sleep(0.1)
        _drain(notify_socket)  # what was sent before the failure was injected
        time.sleep(0.3)
        notify_socket.settimeout(0.3)
        with pytest.raises(TimeoutError):
            notify_socket.recv(64)  # no WATCHDOG=1 while beats fail: systemd would restart it
        assert runtime.counters["heartbeat_errors"] >= 3
        runtime.stop.set()


def _drain(sock: socket.socket) -> None:
    sock.settimeout(0.1)
    with suppress(TimeoutError):
        while True:
            sock.recv(64)
