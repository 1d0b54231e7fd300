"""What the SBC's systemd units say about a service: its command line and the scheduling systemd
gives it, read from deploy/systemd/ so `blimp bench rt` runs what ships.

Only what the bench applies is read: ExecStart, CPUSchedulingPolicy, CPUSchedulingPriority,
CPUAffinity, LimitMEMLOCK, and User / AmbientCapabilities (reported). systemd itself is not
needed: the bench starts each process the way the unit would (`preexec`, run in the child
before exec, as systemd does before it executes the service).
"""

from __future__ import annotations

import shlex
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

UNITS_DIR = Path(__file__).resolve().parents[2] / "deploy" / "systemd"
ONBOARD_UNITS = {"router": "blimp-router-onboard.service", "driver": "blimp-driver.service",
                 "controller": "blimp-controller.service"}
INSTALLED_BLIMP = "/opt/blimp/venv/bin/blimp"


@dataclass(frozen=True)
class UnitScheduling:
    exec_start: tuple[str, ...]
    policy: str | None = None
    """CPUSchedulingPolicy (fifo, rr, other, batch, idle), None when unset."""
    priority: int | None = None
    cpus: tuple[int, ...] | None = None
    memlock_unlimited: bool = False
    user: str | None = None
    capabilities: tuple[str, ...] = ()

    def describe(self) -> str:
        parts = [f"CPUSchedulingPolicy={self.policy or '(default)'}"]
        if self.priority is not None:
            parts.append(f"CPUSchedulingPriority={self.priority}")
        if self.cpus is not None:
            parts.append(f"CPUAffinity={' '.join(map(str, self.cpus))}")
        if self.memlock_unlimited:
            parts.append("LimitMEMLOCK=infinity")
        return " ".join(parts)


def _cpus(value: str) -> tuple[int, ...]:
    out: set[int] = set()
    for part in value.replace(",", " ").split():
        lo, _, hi = part.partition("-")
        out.update(range(int(lo), int(hi or lo) + 1))
    return tuple(sorted(out))


def parse_service(text: str) -> UnitScheduling:
    """The [Service] section's settings the bench applies (later assignments win, as in
    systemd; an empty AmbientCapabilities= resets the list)."""
    section = ""
    values: dict[str, str] = {}
    caps: list[str] = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line[0] in "#;":
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1]
            continue
        if section != "Service" or "=" not in line:
            continue
        key, value = (x.strip() for x in line.split("=", 1))
        if key == "AmbientCapabilities":
            caps = caps + value.split() if value else []
        values[key] = value
    if "ExecStart" not in values:
        raise ValueError("unit has no ExecStart")
    priority = values.get("CPUSchedulingPriority")
    affinity = values.get("CPUAffinity")
    return UnitScheduling(
        exec_start=tuple(shlex.split(values["ExecStart"])),
        policy=values.get("CPUSchedulingPolicy") or None,
        priority=int(priority) if priority else None,
        cpus=_cpus(affinity) if affinity else None,
        memlock_unlimited=values.get("LimitMEMLOCK", "") in ("infinity", "infinity:infinity"),
        user=values.get("User"), capabilities=tuple(caps))


def read_onboard_units(units_dir: Path = UNITS_DIR) -> dict[str, UnitScheduling]:
    return {name: parse_service((units_dir / unit).read_text())
            for name, unit in ONBOARD_UNITS.items()}


def bench_argv(unit: UnitScheduling, blimp: list[str], replace: dict[str, str],
               extra: tuple[str, ...] = (), drop_realtime: bool = False) -> list[str]:
    """The unit's command line for this machine: the installed `blimp` replaced by `blimp`,
    ${VAR} and file paths by `replace` (exact words), `extra` appended (a later flag wins).
    `drop_realtime`: the unit's `--realtime` becomes `off` (the run without the settings)."""
    words = list(unit.exec_start)
    if not words or words[0] != INSTALLED_BLIMP:
        raise ValueError(f"ExecStart does not start {INSTALLED_BLIMP}: {' '.join(words)}")
    out = list(blimp)
    for word in words[1:]:
        for old, new in replace.items():
            word = word.replace(old, new)
        out.append(word)
    if drop_realtime:
        out = [w for i, w in enumerate(out) if w != "--realtime" and
               (i == 0 or out[i - 1] != "--realtime")]
        out += ["--realtime", "off"]
    return out + list(extra)


def preexec_for(unit: UnitScheduling) -> Callable[[], None]:
    """What systemd does to the process before exec for these settings. A step the kernel
    refuses is skipped (a child cannot report back): the caller checks what the child got
    (`os.sched_getscheduler(pid)`) and says so."""
    import contextlib
    import os
    import resource

    policies = {"fifo": os.SCHED_FIFO, "rr": os.SCHED_RR, "other": os.SCHED_OTHER}
    steps: list[Callable[[], None]] = []
    if unit.memlock_unlimited:
        steps.append(lambda: resource.setrlimit(
            resource.RLIMIT_MEMLOCK, (resource.RLIM_INFINITY, resource.RLIM_INFINITY)))
    if unit.cpus is not None:
        cpus = unit.cpus
        steps.append(lambda: os.sched_setaffinity(0, cpus))
    if unit.policy in policies:
        policy = policies[unit.policy]
        param = os.sched_param(0 if policy == os.SCHED_OTHER else unit.priority or 1)
        steps.append(lambda: os.sched_setscheduler(0, policy, param))

    def run() -> None:
        for step in steps:
            with contextlib.suppress(OSError, ValueError):  # ValueError: a hard limit
                step()

    return run
