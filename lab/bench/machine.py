"""What the machine is and how busy it is: cores, load average, versions, and per-process
CPU time and RSS read from /proc (Linux), so every figure can be given with the load it ran under.
"""

from __future__ import annotations

import os
import platform
import sys
from dataclasses import dataclass
from importlib import metadata

PACKAGES = ("eclipse-zenoh", "pydantic", "numpy", "rerun-sdk", "typer")
_CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
_PAGE_BYTES = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def load_average() -> tuple[float, float, float]:
    """The 1, 5 and 15-minute load averages (runnable processes, not a percentage)."""
    one, five, fifteen = os.getloadavg()
    return (round(one, 2), round(five, 2), round(fifteen, 2))


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def package_versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def python_version() -> str:
    return f"{platform.python_implementation()} {sys.version.split()[0]}"


@dataclass(frozen=True)
class ProcSample:
    """One reading of a process: CPU seconds (user + system) and resident memory."""

    cpu_s: float
    rss_bytes: int
    runqueue_wait_s: float = 0.0
    """Summed over threads (/proc/PID/task/*/schedstat): time ready to run but waiting for a
    core, the share of a delay that is the machine's load rather than the process's work."""


def read_proc(pid: int) -> ProcSample | None:
    """CPU time and RSS of `pid` from /proc, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
        with open(f"/proc/{pid}/statm") as f:
            statm = f.read().split()
    except OSError:
        return None
    # The command name (field 2) may hold spaces: split after its closing parenthesis.
    fields = stat.rsplit(")", 1)[1].split()
    utime, stime = int(fields[11]), int(fields[12])
    wait_ns = 0
    try:
        for tid in os.listdir(f"/proc/{pid}/task"):
            try:
                with open(f"/proc/{pid}/task/{tid}/schedstat") as f:
                    wait_ns += int(f.read().split()[1])
            except (OSError, IndexError, ValueError):
                continue
    except OSError:
        pass
    return ProcSample(cpu_s=(utime + stime) / _CLOCK_TICKS_PER_S,
                      rss_bytes=int(statm[1]) * _PAGE_BYTES, runqueue_wait_s=wait_ns / 1e9)
