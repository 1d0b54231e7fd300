"""Zenoh configuration layered from defaults, a JSON5 file from deploy/, then CLI flags."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import zenoh


class ZenohConfigError(ValueError):
    """A Zenoh setting that cannot be used; the message is one line for the CLI."""


@dataclass(frozen=True)
class ZenohSettings:
    """What a service needs to open its session. Flags override the file, the file the defaults."""

    mode: str | None = None  # None: the config file's mode, else zenoh's default (peer)
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: Path | None = None
    multicast_scouting: bool | None = None  # None: the config file's, else off
    extra_json5: dict[str, str] = field(default_factory=dict)  # raw key -> JSON5 value, last
    ingress_limits: tuple[tuple[str, float], ...] = ()
    """(key expression, Hz): per link, zenoh forwards at most one put of the key per 1/Hz to
    this session and drops the rest in its own threads (see `ingress_downsampling`)."""


_MODES = ("peer", "client", "router")
LOOPBACK_LISTEN = "tcp/127.0.0.1:0"
"""Where a peer listens when nothing says otherwise: this machine only, any free port."""
_ENDPOINT_PREFIXES = ("tcp/", "udp/", "tls/", "quic/", "unixsock-stream/", "ws/")


def _check_endpoint(endpoint: str) -> None:
    if endpoint.startswith("unixsock-stream/") and len(endpoint) > len("unixsock-stream/"):
        return
    if not endpoint.startswith(_ENDPOINT_PREFIXES) or ":" not in endpoint.split("/", 1)[1]:
        raise ZenohConfigError(
            f"endpoint {endpoint!r} is not of the form tcp/HOST:PORT (or udp/, tls/, quic/)"
        )


def build_config(settings: ZenohSettings) -> zenoh.Config:
    """Build the zenoh.Config; raises ZenohConfigError with a one-line reason."""
    if settings.mode is not None and settings.mode not in _MODES:
        raise ZenohConfigError(f"zenoh mode {settings.mode!r} is not one of {', '.join(_MODES)}")
    for endpoint in (*settings.connect, *settings.listen):
        _check_endpoint(endpoint)
    if settings.config_file is not None:
        path = Path(settings.config_file)
        if not path.is_file():
            raise ZenohConfigError(f"zenoh config file {path} does not exist")
        try:
            config = zenoh.Config.from_file(str(path))
        except Exception as exc:  # zenoh raises ZError with a multi-line text
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ZenohConfigError(f"zenoh config file {path}: {reason}") from exc
    else:
        config = zenoh.Config()
    try:
        if settings.mode is not None:
            config.insert_json5("mode", json.dumps(settings.mode))
        if settings.connect:
            config.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
        if settings.listen:
            config.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
        # Safe defaults unless asked for (a flag or a config file): no multicast scouting, and a
        # peer listens on loopback only, not on every interface (zenoh's own defaults).
        multicast = settings.multicast_scouting
        if multicast is None and (settings.config_file is None or settings.connect
                                  or settings.listen):
            multicast = False
        if multicast is not None:
            config.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
        if (settings.config_file is None and not settings.listen
                and settings.mode in (None, "peer")):
            config.insert_json5("listen/endpoints", json.dumps([LOOPBACK_LISTEN]))
        if settings.connect:
            # Reconnect quickly after a router or peer restart (default backoff resumes in 2-4 s).
            config.insert_json5(
                "connect/retry",
                json.dumps(
                    {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}
                ),
            )
        if (settings.ingress_limits and json.loads(config.get_json("downsampling")) == []
                and json.loads(config.get_json("mode")) in (None, "peer", "router")):
            # Not behind a router (client mode): there every publisher shares the router's one
            # link, and a limit on it would drop the real messages among a flood's.
            config.insert_json5("downsampling", json.dumps(
                ingress_downsampling(settings.ingress_limits)))
        for key, value in settings.extra_json5.items():
            config.insert_json5(key, value)
    except Exception as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ZenohConfigError(f"zenoh config: {reason}") from exc
    return config


def ingress_downsampling(limits: tuple[tuple[str, float], ...]) -> list[dict[str, object]]:
    """Zenoh's downsampling interceptor, on the ingress of every link, one rule per key.

    Why: a peer that floods a key (the 2-byte `{}` at 300k puts/s) would otherwise have every put
    handed to Python, where it competes with the control loop for the interpreter. Zenoh makes
    one such interceptor per transport, so the limit applies to each connected peer on its own:
    the flooder's link is thinned to `Hz` puts per second in zenoh's threads, the real pilot's or
    driver's link (a separate peer) is untouched. Behind a router every publisher shares the
    router's link, so a client session gets no limit (there the router's access control decides
    who may publish at all). A legitimate burst (a stall, then many messages at once) loses all
    but the first of each 1/Hz.
    """
    return [{"id": "ingress_limits", "flows": ["ingress"], "messages": ["put"],
             "rules": [{"key_expr": key, "freq": hz} for key, hz in limits]}]
