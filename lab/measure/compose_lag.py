"""The web viewer's lag against the `docker compose` stack (podman-compose here), measured.

A measuring tool, not a test (it builds an image): `python -m lab.measure.compose_lag
[--session-s 60] [--viewport 640x360] [--out F.json]`. It builds the project's image from this
worktree under its own tag, brings docker-compose.yml up under its own project name and ports
(as tests/deploy/test_compose_podman.py does: podman, deploy/container/containers.conf, the local
base image), opens the web viewer's page in headless Chromium, and every second compares the
newest IMU sample (a Zenoh client on the router's published port) with the viewer's cursor.
Then brings the stack down. Prints one JSON line (the summary of `lag_session.summary`).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from lab.bench.processes import REPO
from lab.measure.lag_session import summary, write_record
from lab.measure.viewer_state import (
    CHROMIUM,
    CHROMIUM_ARGS,
    STARTED_JS,
    VIEWER_STATE_JS,
    viewer_times,
)
from services.sim import free_tcp_port as free_port

IMAGE = "localhost/blimp-assist:live-lag"
BASES = ("docker.io/library/python:3.11-slim", "localhost/blimp-base:bookworm")
CONTAINERS_CONF = REPO / "deploy" / "container" / "containers.conf"


def _run(argv: list[str], timeout_s: float, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=timeout_s,
                          stdin=subprocess.DEVNULL,
                          env={**os.environ, "CONTAINERS_CONF": str(CONTAINERS_CONF), **env})


def _build() -> str:
    base = next((b for b in BASES if _run(["podman", "image", "exists", b], 30).returncode == 0),
                None)
    if base is None:
        raise SystemExit("no base image here (run tests/deploy/test_compose_podman.py once)")
    wheels = _run(["bash", "deploy/container/wheelhouse.sh", "vehicle,ground"], 600,
                  PYTHON=sys.executable)
    if wheels.returncode != 0:
        raise SystemExit(wheels.stderr[-2000:])
    build = _run(["podman", "build", "-q", "-f", "deploy/Dockerfile", "--build-arg",
                  f"BASE_IMAGE={base}", "-t", IMAGE, "."], 900)
    if build.returncode != 0:
        raise SystemExit(build.stderr[-3000:])
    return base


def main() -> None:
    from playwright.sync_api import sync_playwright

    from schemas.topics import IMU
    from services.common.bus import ZenohBus
    from services.common.zenoh_config import ZenohSettings, build_config

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--session-s", type=float, default=60.0)
    ap.add_argument("--viewport", default="640x360")
    ap.add_argument("--budget-s", type=float, default=1.0)
    ap.add_argument("--out")
    args = ap.parse_args()
    started = time.monotonic()
    base = _build()
    built_s = time.monotonic() - started
    project = f"blimplag{os.getpid()}"
    ports = {"BLIMP_ROUTER_PORT": free_port(), "BLIMP_WEB_PORT": free_port(),
             "BLIMP_GRPC_PORT": free_port()}
    env = {**{k: str(v) for k, v in ports.items()}, "BLIMP_IMAGE": IMAGE,
           "BLIMP_BASE_IMAGE": base}
    compose = ["podman-compose", "-p", project]
    url = (f"http://127.0.0.1:{ports['BLIMP_WEB_PORT']}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"
           f"{ports['BLIMP_GRPC_PORT']}%2Fproxy")
    samples: list[tuple[float, float]] = []
    readings: list[dict[str, float | None]] = []
    load_before = os.getloadavg()
    try:
        up = _run([*compose, "up", "-d"], 300, **env)
        if up.returncode != 0:
            raise SystemExit(up.stderr[-2000:])
        newest = {"t": float("nan")}
        settings = ZenohSettings(mode="client",
                                 connect=(f"tcp/127.0.0.1:{ports['BLIMP_ROUTER_PORT']}",))
        opened_by = time.monotonic() + 120
        while True:  # the router container may not listen yet
            try:
                bus_cm = ZenohBus(build_config(settings), "lagwatch")
                break
            except Exception:
                if time.monotonic() > opened_by:
                    raise
                time.sleep(1.0)
        with bus_cm as bus:
            bus.subscribe(IMU, lambda m, _k: newest.__setitem__("t", m.header.stamp_s),
                          vehicle_id="blimp1")
            deadline = time.monotonic() + 180
            while newest["t"] != newest["t"] and time.monotonic() < deadline:
                time.sleep(0.5)  # the stack is up when the IMU flows
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                            args=CHROMIUM_ARGS)
                w, h = (int(v) for v in args.viewport.split("x"))
                page = browser.new_page(viewport={"width": w, "height": h})
                page.goto(url, wait_until="domcontentloaded", timeout=60_000)
                page.wait_for_function(STARTED_JS, timeout=120_000)
                end = time.monotonic() + args.session_s
                while time.monotonic() < end:
                    asked = time.monotonic()
                    cursor = viewer_times(bytes(page.evaluate(VIEWER_STATE_JS))).cursor.get(
                        "vehicle_time")
                    sample_t = newest["t"]
                    readings.append({"newest_sample_s": sample_t,
                                     "cursor_s": None if cursor is None else cursor / 1e9})
                    if cursor is not None and sample_t == sample_t:
                        samples.append((sample_t, sample_t - cursor / 1e9))
                    time.sleep(max(0.0, 1.0 - (time.monotonic() - asked)))
                browser.close()
    finally:
        _run([*compose, "down"], 300, **env)
        _run(["podman", "network", "rm", "-f", f"{project}_default"], 60)
    report = {"viewer": f"web viewer on the compose stack, headless Chromium {args.viewport}",
              "image_built_s": round(built_s), "load_before": load_before,
              "load_after": os.getloadavg(), **(summary(samples, args.budget_s) if samples
                                                else {"readings": 0})}
    if args.out:
        write_record(Path(args.out), {"summary": report, "readings": readings})
    print(json.dumps(report), flush=True)


if __name__ == "__main__":
    main()
