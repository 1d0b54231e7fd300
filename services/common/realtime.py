"""What an onboard service does for its own timing: the scheduler when asked, memory locking, and
the garbage collector kept out of the control loop.

A deployment gets the scheduler from its systemd unit (CPUSchedulingPolicy=fifo, inherited by
every thread); `--realtime` says what the process adds itself (`parse_realtime`):

- `gc`: after start-up every object that exists is collected once and frozen (`gc.freeze()`:
  the collector never walks them again), automatic collections are moved out of reach (the
  young threshold raised to `BACKSTOP_YOUNG`), and the service collects at its safe points:
  right after a control step has published its command, when CPython's own thresholds say a
  generation is due (`due_generation`). A pause then lands in the idle part of the period
  instead of inside a step.
- `mlock`: `mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)` after start-up, so no page of the
  process is paged out and faulted back in mid-step; ONFAULT so thread stacks and arenas are not
  populated up front. Only when permitted (CAP_IPC_LOCK, or an unlimited RLIMIT_MEMLOCK:
  LimitMEMLOCK=infinity in the unit): with a finite limit MCL_FUTURE would make a later
  allocation fail, which is worse than paging.
- `fifo:PRIO`: SCHED_FIFO at PRIO (1-99) for every thread of the process, for a deployment
  without systemd; `cpus:LIST` pins the process (`0,1` or `1-3`).

Anything the kernel refuses fails soft: the service logs the reason once and runs on (default
scheduling is slower, never unsafe). `off` does nothing: the behaviour before these settings.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import logging
import os
import resource
from collections.abc import Iterable
from dataclasses import dataclass, field

log = logging.getLogger("realtime")

DEFAULT_SPEC = "gc"
"""What the onboard services do when not told: keep the collector out of the loop (free, and
needs no privilege). Memory locking and the scheduler are the unit's to ask for."""
BACKSTOP_YOUNG = 50_000
"""Young-generation threshold while the safe points collect: only a service whose safe points
stopped coming (no IMU for a long time) meets it, so memory stays bounded even then."""
MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4
CAP_IPC_LOCK_BIT = 14


class RealtimeSpecError(ValueError):
    """A `--realtime` value that cannot be used; the message is one line for the CLI."""


@dataclass(frozen=True)
class RealtimeSettings:
    gc: bool = False
    mlock: bool = False
    fifo_priority: int | None = None
    cpus: tuple[int, ...] | None = None

    @property
    def off(self) -> bool:
        return self == RealtimeSettings()


def _cpu_list(text: str) -> tuple[int, ...]:
    cpus: set[int] = set()
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        if not lo.isdigit() or (hi and not hi.isdigit()):
            raise RealtimeSpecError(f"cpus:{text}: use CPU numbers like 1 or 0,1 or 0-3")
        first, last = int(lo), int(hi or lo)
        if last < first:
            raise RealtimeSpecError(f"cpus:{text}: {part} is an empty range")
        cpus.update(range(first, last + 1))
    return tuple(sorted(cpus))


def parse_realtime(spec: str) -> RealtimeSettings:
    """`off`, or a comma list of `gc`, `mlock`, `fifo:PRIO` (1-99), `cpus:LIST`."""
    text = spec.strip().lower()
    if text == "off":
        return RealtimeSettings()
    gc_on = mlock = False
    fifo: int | None = None
    cpus: tuple[int, ...] | None = None
    # `cpus:0,1` holds a comma: items are split on commas not followed by a CPU number.
    items: list[str] = []
    for raw in text.split(","):
        if items and items[-1].startswith("cpus:") and raw[:1].isdigit():
            items[-1] += "," + raw
        else:
            items.append(raw)
    for item in items:
        name, _, value = item.partition(":")
        if name == "gc" and not value:
            gc_on = True
        elif name == "mlock" and not value:
            mlock = True
        elif name == "fifo":
            if not value.isdigit() or not 1 <= int(value) <= 99:
                raise RealtimeSpecError(f"--realtime {spec}: fifo:PRIO needs a priority 1-99")
            fifo = int(value)
        elif name == "cpus" and value:
            cpus = _cpu_list(value)
        else:
            raise RealtimeSpecError(f"--realtime {spec}: {item!r} is not one of off, gc, mlock, "
                                    "fifo:PRIO, cpus:LIST")
    return RealtimeSettings(gc=gc_on, mlock=mlock, fifo_priority=fifo, cpus=cpus)


def due_generation(counts: tuple[int, int, int], thresholds: tuple[int, int, int]) -> int | None:
    """The generation CPython's own rule would collect now (the oldest whose count passed its
    threshold, given the young one did), or None: the same policy, run at a safe point."""
    if counts[0] <= thresholds[0]:
        return None
    for generation in (2, 1):
        if counts[generation] > thresholds[generation]:
            return generation
    return 0


def memlock_permitted(limit_bytes: int, cap_eff_mask: int) -> tuple[bool, str]:
    """Whether mlockall with MCL_FUTURE is safe: unlimited RLIMIT_MEMLOCK or CAP_IPC_LOCK."""
    if cap_eff_mask >> CAP_IPC_LOCK_BIT & 1:
        return True, "CAP_IPC_LOCK"
    if limit_bytes == resource.RLIM_INFINITY:
        return True, "RLIMIT_MEMLOCK unlimited"
    return False, (f"RLIMIT_MEMLOCK is {limit_bytes} bytes and no CAP_IPC_LOCK (the unit's "
                   "LimitMEMLOCK=infinity or AmbientCapabilities=CAP_IPC_LOCK allow it)")


@dataclass
class SafePointGc:
    """The collections a service runs at its safe points (counted for the heartbeat)."""

    thresholds: tuple[int, int, int] = (700, 10, 10)
    enabled: bool = False
    collections: int = 0
    full_collections: int = 0

    def __call__(self) -> None:
        if not self.enabled:
            return
        generation = due_generation(gc.get_count(), self.thresholds)
        if generation is None:
            return
        gc.collect(generation)
        self.collections += 1
        if generation == 2:
            self.full_collections += 1


@dataclass
class RealtimeState:
    """What was applied, for the log line and the heartbeat (`rt.*` counters)."""

    settings: RealtimeSettings
    policy: str = "SCHED_OTHER"
    priority: int = 0
    memory_locked: bool = False
    frozen_objects: int = 0
    refused: list[str] = field(default_factory=list)
    safe_point: SafePointGc = field(default_factory=SafePointGc)

    def counters(self) -> dict[str, int]:
        return {"rt.fifo_priority": self.priority if self.policy == "SCHED_FIFO" else 0,
                "rt.memory_locked": int(self.memory_locked),
                "rt.gc_frozen_objects": self.frozen_objects,
                "rt.gc_safe_point_collections": self.safe_point.collections,
                "rt.gc_safe_point_full_collections": self.safe_point.full_collections}

    def summary(self) -> str:
        s = self.settings
        parts = [f"scheduler {self.policy}" + (f" {self.priority}" if self.priority else "")]
        if s.cpus is not None:
            parts.append(f"cpus {','.join(map(str, sorted(os.sched_getaffinity(0))))}")
        if s.mlock:
            parts.append("memory locked" if self.memory_locked else "memory not locked")
        if s.gc:
            parts.append(f"gc: {self.frozen_objects} objects frozen, collections at safe points")
        return "; ".join(parts) + "".join(f"; not applied: {r}"
                                                        for r in self.refused)


def _policy_name(policy: int) -> str:
    names = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR"}
    return names.get(policy, f"policy {policy}")


def set_process_scheduler(policy: int, priority: int,
                          cpus: Iterable[int] | None = None) -> None:
    """Every thread of this process (threads started later inherit it from their creator)."""
    for tid in sorted(int(t) for t in os.listdir("/proc/self/task")):
        with contextlib.suppress(ProcessLookupError):  # a thread that just ended
            os.sched_setscheduler(tid, policy, os.sched_param(priority))
            if cpus is not None:
                os.sched_setaffinity(tid, cpus)


def _cap_eff() -> int:
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status") as f:
        for line in f:
            if line.startswith("CapEff:"):
                return int(line.split()[1], 16)
    return 0


def prepare(settings: RealtimeSettings) -> RealtimeState:
    """Before the transport starts: the scheduler and the CPUs, so its threads inherit them."""
    state = RealtimeState(settings)
    if settings.cpus is not None:
        try:
            os.sched_setaffinity(0, settings.cpus)
        except OSError as exc:
            state.refused.append(f"cpus {settings.cpus}: {exc.strerror}")
    if settings.fifo_priority is not None:
        try:
            set_process_scheduler(os.SCHED_FIFO, settings.fifo_priority)
        except OSError as exc:  # EPERM without CAP_SYS_NICE / LimitRTPRIO
            state.refused.append(f"SCHED_FIFO {settings.fifo_priority}: {exc.strerror} "
                                 "(needs CAP_SYS_NICE or LimitRTPRIO)")
    policy = os.sched_getscheduler(0)
    state.policy = _policy_name(policy)
    state.priority = os.sched_getparam(0).sched_priority
    return state


def _mlockall() -> str | None:
    """None when locked, else the reason."""
    permitted, why = memlock_permitted(resource.getrlimit(resource.RLIMIT_MEMLOCK)[0], _cap_eff())
    if not permitted:
        return why
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) != 0:
        return f"mlockall: {os.strerror(ctypes.get_errno())}"
    return None


def started(state: RealtimeState) -> None:
    """After start-up (imports done, the session open, subscriptions declared)."""
    if state.settings.mlock:
        refused = _mlockall()
        state.memory_locked = refused is None
        if refused:
            state.refused.append(refused)
    if state.settings.gc:
        gc.collect()
        gc.freeze()
        state.frozen_objects = gc.get_freeze_count()
        state.safe_point.thresholds = gc.get_threshold()  # type: ignore[assignment]
        young, older, oldest = state.safe_point.thresholds
        gc.set_threshold(max(BACKSTOP_YOUNG, young), older, oldest)
        state.safe_point.enabled = True
    if state.settings.off:
        return
    (log.warning if state.refused else log.info)("%s", state.summary())
