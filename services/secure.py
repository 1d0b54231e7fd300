"""A secured session on one machine: the shipped certificate script and Zenoh configs, made
concrete for a local router (`blimp sim --secure`, and the security tests).

`prepare(work_dir, port)` issues a CA, the router's and each role's certificates and passwords
with deploy/certs/make-certs.sh (once per work_dir), then writes the shipped configs of
deploy/zenoh/ with their certificate paths pointing into work_dir and their endpoints at
127.0.0.1:port. Nothing else changes in them, so what flies here is what ships.
"""

from __future__ import annotations

import json
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEPLOY_ZENOH = REPO / "deploy" / "zenoh"
MAKE_CERTS = REPO / "deploy" / "certs" / "make-certs.sh"
ROLES = ("vehicle", "ground", "telemetry")
SERVICE_ROLES = {"driver": "vehicle", "controller": "vehicle", "pilot": "ground",
                 "telemetry": "telemetry"}
_ENDPOINT = re.compile(r'"(tls|tcp)/[0-9.]+:7447"')


class SecureSetupError(RuntimeError):
    """The certificates or configs could not be made; the message is one line for the CLI."""


def make_certs(certs_dir: Path, *router_hosts: str) -> None:
    """Run deploy/certs/make-certs.sh into certs_dir (existing files are kept); the router's
    certificate also names `router_hosts`."""
    try:
        result = subprocess.run(["bash", str(MAKE_CERTS), str(certs_dir), *router_hosts],
                                capture_output=True,
                                text=True, timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise SecureSetupError(f"make-certs.sh: {exc}") from exc
    if result.returncode != 0:
        lines = (result.stderr.strip() or result.stdout.strip() or "failed").splitlines()
        raise SecureSetupError(f"make-certs.sh: {lines[-1]}")


def read_users(certs_dir: Path) -> dict[str, str]:
    """users.txt as {user: password}."""
    users: dict[str, str] = {}
    for line in (certs_dir / "users.txt").read_text().splitlines():
        if ":" in line:
            user, password = line.split(":", 1)
            users[user] = password
    return users


def materialise(template: str, certs_dir: Path, port: int, out: Path,
                password: str | None = None) -> Path:
    """Write deploy/zenoh/TEMPLATE with paths into certs_dir and the endpoint on 127.0.0.1."""
    text = (DEPLOY_ZENOH / template).read_text()
    text = text.replace('"deploy/certs/', json.dumps(str(certs_dir))[:-1] + "/")
    text = _ENDPOINT.sub(lambda m: f'"{m.group(1)}/127.0.0.1:{port}"', text)
    if password is not None:
        text = text.replace('"replace-with-the-users.txt-password"', json.dumps(password))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return out


@dataclass(frozen=True)
class SecureSession:
    """What `blimp sim --secure` starts: the router, and each service's Zenoh arguments."""

    certs_dir: Path
    router_config: Path
    client_configs: dict[str, Path]  # role -> config
    port: int

    def zenoh_args(self, service: str) -> tuple[str, ...]:
        return ("--zenoh-config", str(self.client_configs[SERVICE_ROLES[service]]))

    def router_argv(self, python: str, vehicle_id: str) -> list[str]:
        return [python, "-m", "services.cli", "router", "--vehicle-id", "ground",
                "--zenoh-config", str(self.router_config)]


def prepare(work_dir: Path, port: int, flavour: str = "mtls") -> SecureSession:
    """Certificates (once) and configs for a router on 127.0.0.1:port.

    flavour: "mtls" (roles by certificate), "tls" (TLS + user/password) or "userpass".
    """
    if flavour not in ("mtls", "tls", "userpass"):
        raise SecureSetupError(f"unknown flavour {flavour!r}")
    certs = work_dir / "certs"
    make_certs(certs)
    configs = work_dir / "zenoh"
    router = materialise(f"router-{flavour}.json5", certs, port, configs / "router.json5")
    clients: dict[str, Path] = {}
    users = read_users(certs) if flavour != "mtls" else {}
    for role in ROLES:
        out = configs / f"client-{role}.json5"
        if flavour == "mtls":
            clients[role] = materialise(f"client-mtls-{role}.json5", certs, port, out)
        else:
            path = materialise(f"client-{flavour}.json5", certs, port, out, users[role])
            path.write_text(path.read_text().replace('user: "ground"', f'user: "{role}"'))
            clients[role] = path
    return SecureSession(certs, router, clients, port)


def secure_sim(config: object, work_dir: Path) -> None:
    """Make a `services.sim.SimConfig` fly through a local mutual-TLS router with per-role access
    control: every child a client of the router with its role's certificate; the driver waits
    only for the controller's and the pilot's heartbeats (telemetry may publish nothing)."""
    import sys

    from services.common.keys import init_keys
    from services.sim import free_tcp_port

    work_dir = work_dir.resolve()  # the session file's paths work from any folder
    session = prepare(work_dir, free_tcp_port(), "mtls")
    keys = work_dir / "keys"
    init_keys(keys)  # the role keys that sign commands, apart from the certificates
    config.keys_dir = keys  # type: ignore[attr-defined]
    config.session_endpoints = (f"tls/127.0.0.1:{session.port}",)  # type: ignore[attr-defined]
    config.session_configs = {role: str(path.resolve())  # type: ignore[attr-defined]
                              for role, path in session.client_configs.items()}
    config.zenoh_args = {name: session.zenoh_args(name) for name in SERVICE_ROLES}  # type: ignore[attr-defined]
    config.router_argv = tuple(session.router_argv(sys.executable, "ground"))  # type: ignore[attr-defined]
    config.wait_for = ("controller", "pilot")  # type: ignore[attr-defined]
