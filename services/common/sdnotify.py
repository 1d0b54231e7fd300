"""systemd's service notification protocol (sd_notify), in a few lines and no dependency.

Under a unit with `Type=notify` and `WatchdogSec=`, systemd passes the path of a datagram socket
in NOTIFY_SOCKET; the service sends "READY=1" when up, "WATCHDOG=1" at least every WatchdogSec
(systemd restarts a service that stops sending), and "STOPPING=1" on its way out. Without
NOTIFY_SOCKET (not under systemd) every call is a no-op.
"""

from __future__ import annotations

import os
import socket


def sd_notify(state: str) -> bool:
    """Send `state` (e.g. "WATCHDOG=1") to systemd; True if sent, False if not under systemd."""
    address = os.environ.get("NOTIFY_SOCKET")
    if not address:
        return False
    if address.startswith("@"):  # an abstract socket name
        address = "\0" + address[1:]
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC) as sock:
            sock.connect(address)
            sock.sendall(state.encode())
    except OSError:
        return False  # systemd gone (shutdown) or a stale variable: nothing to tell
    return True
