"""A `blimp sim` session watched for viewer lag: the sim, its output, the newest IMU sample.

Shared by the web and native viewer lag tests (`test_web_lag.py`, `test_native_lag.py`): the
lag is the vehicle time of the newest IMU sample on the bus (a Zenoh subscriber that found the
session through its session file) minus the time the viewer's cursor shows. Also the summary
(median, p95, max after the viewer's start-up) and the README figure.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import statistics
import subprocess
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from lab.bench.processes import BLIMP, child_env
from schemas.topics import IMU


class Output:
    """A process's output, read on a thread so its pipe never fills."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen[str]) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            self.lines.append(line)

    def find(self, pattern: str, deadline: float) -> str:
        while time.monotonic() < deadline:
            for line in list(self.lines):
                found = re.search(pattern, line)
                if found:
                    return found.group(1)
            time.sleep(0.2)
        raise AssertionError(f"{pattern!r} not in the output:\n{''.join(self.lines[-40:])}")

    def text(self) -> str:
        return "".join(self.lines)

    def close(self, proc: subprocess.Popen[str]) -> None:
        """After the process ended: the reader has met the end of the pipe; close the pipe."""
        self._thread.join(5)
        if proc.stdout is not None:
            proc.stdout.close()


@dataclass
class Session:
    proc: subprocess.Popen[str]
    output: Output
    newest: dict[str, float] = field(default_factory=lambda: {"t": float("nan")})

    @property
    def newest_sample_s(self) -> float:
        return self.newest["t"]


@contextlib.contextmanager
def watched_sim(tmp_path: Path, vehicle_id: str, session_s: float,
                *sim_args: str) -> Iterator[Session]:
    """`blimp sim` for `session_s` with a synthetic pilot, and a subscriber to its IMU."""
    from services.common.bus import ZenohBus
    from services.common.zenoh_config import ZenohSettings, build_config
    from services.session import find_session

    runtime = tmp_path / "rt"
    run_env = {**child_env(), "BLIMP_RUNTIME_DIR": str(runtime)}
    proc = subprocess.Popen(
        [*BLIMP, "sim", "--vehicle-id", vehicle_id, "--duration", f"{session_s:g}",
         "--pilot", "synthetic:1", "--pilot-set", "exit_when_done=false", *sim_args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env=run_env,
        start_new_session=True, stdin=subprocess.DEVNULL)
    session = Session(proc, Output(proc))
    try:
        session.output.find(r"\[sim *\] (session) ", time.monotonic() + 90)
        os.environ["BLIMP_RUNTIME_DIR"] = str(runtime)  # find_session reads it at call time
        try:
            info = find_session(vehicle_id)
        finally:
            del os.environ["BLIMP_RUNTIME_DIR"]
        assert info is not None, "blimp sim wrote no session file"
        with ZenohBus(build_config(ZenohSettings(connect=info.endpoints)), vehicle_id) as bus:
            bus.subscribe(IMU, lambda m, _k: session.newest.__setitem__("t", m.header.stamp_s))
            yield session
        proc.wait(60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        session.output.close(proc)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def summary(samples: list[tuple[float, float]], budget_s: float) -> dict[str, float | int]:
    """Lag statistics of (newest sample s, lag s) readings, split at the viewer's warm-up: the
    first reading within the budget (before it the viewer was starting: Wasm, shaders, the data
    that queued meanwhile). `warmup_s` is how long that took in vehicle time."""
    start = next((i for i, (_, lag) in enumerate(samples) if lag <= budget_s), len(samples))
    live = [lag for _, lag in samples[start:]]
    out: dict[str, float | int] = {"readings": len(samples), "live_readings": len(live),
                                   "warmup_s": round(samples[start][0] - samples[0][0], 2)
                                   if start < len(samples) else float("nan")}
    if live:
        out |= {"median_lag_s": round(statistics.median(live), 3),
                "p95_lag_s": round(percentile(live, 0.95), 3),
                "max_lag_s": round(max(live), 3),
                "live_span_s": round(samples[-1][0] - samples[start][0], 1)}
    return out


def draw(samples: list[tuple[float, float]], path: Path, budget_s: float, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, lag = zip(*samples, strict=True)
    fig, ax = plt.subplots(figsize=(7, 2.6), dpi=110)
    ax.plot(t, lag, marker=".", lw=1, label="viewer lag")
    ax.axhline(budget_s, color="tab:red", ls="--", lw=1, label=f"{budget_s:g} s budget")
    ax.set_xlabel("vehicle time of the newest sample (s)")
    ax.set_ylabel("lag (s)")
    if max(lag) > 3 * budget_s:  # a warm-up: log above 2 s so the live part stays readable
        ax.set_yscale("symlog", linthresh=2.0)
    ax.set_ylim(bottom=0.0, top=max(budget_s * 1.5, max(lag) * 1.2))
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def write_record(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1) + "\n")
