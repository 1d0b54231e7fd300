"""Telemetry's own health view of one vehicle as a markdown table: each service's state, uptime
and last heartbeat age (STALE past `stale_after_s`), then each topic's rate and counts."""

from __future__ import annotations

from schemas.health import Heartbeat, ServiceState


def health_summary(last_heartbeat: dict[str, Heartbeat], last_arrival_s: dict[str, float],
                   last_live_state: dict[str, str], rates_hz: dict[str, float],
                   counts: dict[str, dict[str, int]], arrival_s: float,
                   stale_after_s: float, recording: str | None = None) -> str:
    """`last_live_state`: per service its last state before STOPPING (how the session ran);
    `counts`: {topic name: {"received": n, "dropped": n, "rejected": n}}; `recording`: one line
    on the recording file (its failures first of all)."""
    lines = [recording, ""] if recording else []
    lines += ["| service | state | uptime s | last seen s ago |", "|---|---|---|---|"]
    for svc in sorted(last_heartbeat):
        hb = last_heartbeat[svc]
        age = arrival_s - last_arrival_s[svc]
        state = hb.state.value
        if hb.state is ServiceState.STOPPING:  # the session's end: say how it ran
            state = f"{last_live_state.get(svc, 'starting')}, then stopped"
        if age > stale_after_s:
            state = f"**STALE** ({state})"
        lines.append(f"| {svc} | {state} | {hb.uptime_s:.0f} | {age:.1f} |")
    if not last_heartbeat:
        lines.append("| (no heartbeat yet) | | | |")
    lines += ["", "| topic | rate Hz | received | dropped | rejected |",
              "|---|---|---|---|---|"]
    for name in sorted(set(rates_hz) | set(counts)):
        c = counts.get(name, {})
        lines.append(f"| {name} | {rates_hz.get(name, 0.0):.1f} | {c.get('received', 0)} | "
                     f"{c.get('dropped', 0)} | {c.get('rejected', 0)} |")
    return "\n".join(lines)
