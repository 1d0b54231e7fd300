"""Measure a live viewer's lag on `blimp sim --web` in headless Chromium, one variant at a time.

A profiling tool (not a test): `python -m lab.measure.lag_probe --label NAME [options]`
starts `blimp sim --web`, opens the web viewer in Chromium through Playwright, and every second
reads the viewer's cursor and data range (`lab.measure.viewer_state`) beside the newest IMU
sample on the bus. It prints one JSON line: lag median / p95 / max, how long the page took to
answer, the data range's lag (what the viewer has ingested, apart from where its cursor is), the
page's frames per second (a requestAnimationFrame counter), the CPU seconds per wall second of
the browser's processes and threads (the sim's have exited by then: not counted), and the
messages telemetry sent live. `--trace F` records 10 s of Chrome trace. Options change one
thing each: the URL (`--url-extra '&renderer=webgl'`), Chromium flags, the viewport, telemetry
settings (`--telemetry-set`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

from lab.bench.processes import BLIMP, child_env
from lab.measure.lag_session import Output
from lab.measure.viewer_state import VIEWER_STATE_JS, viewer_times
from services.sim import free_tcp_port as free_port

CHROMIUM = "/usr/bin/chromium"
STARTED_JS = """() => {
  const canvas = document.getElementById('the_canvas_id');
  return window._handle !== undefined && canvas !== null && canvas.classList.contains('visible');
}"""


def _cpu_s(procs: list[psutil.Process]) -> float:
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            pass
    return total


def _tree(pid: int) -> list[psutil.Process]:
    try:
        root = psutil.Process(pid)
        return [root, *root.children(recursive=True)]
    except psutil.Error:
        return []


def _by_name(procs: list[psutil.Process], needle: str) -> list[psutil.Process]:
    out = []
    for p in procs:
        try:
            if needle in " ".join(p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


FRAMES_JS = """() => { window.__blimpFrames = 0;
  const tick = () => { window.__blimpFrames++; requestAnimationFrame(tick); };
  requestAnimationFrame(tick); }"""


def _all_cpu() -> dict[tuple[int, str], float]:
    out = {}
    for p in psutil.process_iter(["pid", "name", "cmdline", "cpu_times"]):
        try:
            t = p.info["cpu_times"]
            cmd = " ".join(p.info["cmdline"] or [])
            kind = re.search(r"--type=([\w-]+)", cmd)
            name = p.info["name"] + (f":{kind.group(1)}" if kind else "")
            if "services.cli" in cmd or "blimp" in cmd:
                name = " ".join(a for a in (p.info["cmdline"] or [])[2:4])
            out[(p.info["pid"], name)] = t.user + t.system
        except (psutil.Error, TypeError):
            pass
    return out


def _threads(procs: list[psutil.Process]) -> dict[tuple[int, str], float]:
    out = {}
    for p in procs:
        try:
            kind = re.search(r"--type=([\w-]+)", " ".join(p.cmdline())).group(1)
            for t in p.threads():
                try:
                    comm = Path(f"/proc/{p.pid}/task/{t.id}/comm").read_text().strip()
                except OSError:
                    comm = "?"
                out[(t.id, f"{kind}/{comm}")] = t.user_time + t.system_time
        except (psutil.Error, AttributeError):
            pass
    return out


def _top(before: dict, after: dict, wall: float) -> list[tuple[str, float]]:
    use: dict[str, float] = {}
    for key, t in after.items():
        use[key[1]] = use.get(key[1], 0.0) + (t - before.get(key, 0.0)) / wall
    return [(k, round(v, 2)) for k, v in sorted(use.items(), key=lambda kv: -kv[1])[:10]]


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def summarise(readings: list[dict]) -> dict:
    lags = [r["lag_s"] for r in readings if r.get("lag_s") is not None]
    ingest = [r["ingest_lag_s"] for r in readings if r.get("ingest_lag_s") is not None]
    answers = [r["page_answer_s"] for r in readings]
    out: dict = {"readings": len(readings), "lag_readings": len(lags)}
    if lags:
        out |= {"lag_first_s": round(lags[0], 2), "lag_median_s": round(statistics.median(lags), 2),
                "lag_p95_s": round(pct(lags, 0.95), 2), "lag_max_s": round(max(lags), 2),
                "lag_last_s": round(lags[-1], 2)}
    if ingest:
        out |= {"ingest_lag_median_s": round(statistics.median(ingest), 2),
                "ingest_lag_max_s": round(max(ingest), 2)}
    if answers:
        out |= {"answer_median_s": round(statistics.median(answers), 3),
                "answer_max_s": round(max(answers), 2)}
    return out


def run(args: argparse.Namespace) -> dict:
    from playwright.sync_api import sync_playwright

    from schemas.topics import IMU
    from services.common.bus import ZenohBus
    from services.common.zenoh_config import ZenohSettings, build_config
    from services.session import find_session

    vid = args.vehicle_id
    tmp = Path(tempfile.mkdtemp(prefix="lagprobe-"))
    runtime = tmp / "rt"
    web_port, grpc_port = free_port(), free_port()
    run_env = {**child_env(), "BLIMP_RUNTIME_DIR": str(runtime), **dict(kv.split("=", 1)
                                                                  for kv in args.env)}
    sets = []
    for kv in [f"web_port={web_port}", f"grpc_port={grpc_port}", *args.telemetry_set]:
        sets += ["--telemetry-set", kv]
    argv = [*BLIMP, "sim", "--web", "--vehicle-id", vid, "--duration", f"{args.session_s:g}",
            "--pilot", "synthetic:1", "--pilot-set", "exit_when_done=false", *sets,
            *args.sim_arg]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp, env=run_env, start_new_session=True,
                            stdin=subprocess.DEVNULL)
    output = Output(proc)
    if args.autogroup_nice is not None:
        # Linux autogroup scheduling: CPU is shared between sessions first, and `nice` works
        # only inside a session; this gives the measured processes' sessions a priority.
        for pid in (os.getpid(), proc.pid):
            Path(f"/proc/{pid}/autogroup").write_text(str(args.autogroup_nice))
    readings: list[dict] = []
    cpu: dict[str, float] = {}
    load_before = os.getloadavg()
    try:
        url = output.find(r"web viewer: (\S+)", time.monotonic() + 90) + args.url_extra
        os.environ["BLIMP_RUNTIME_DIR"] = str(runtime)
        try:
            info = find_session(vid)
        finally:
            del os.environ["BLIMP_RUNTIME_DIR"]
        assert info is not None, "blimp sim wrote no session file"
        newest = {"t": float("nan")}
        if args.join_after_s:
            time.sleep(args.join_after_s)  # a viewer that joins mid-session
        with ZenohBus(build_config(ZenohSettings(connect=info.endpoints)), vid) as bus:
            bus.subscribe(IMU, lambda m, _k: newest.__setitem__("t", m.header.stamp_s))
            with sync_playwright() as p:
                chromium_args = [a for a in args.chromium_arg]
                browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                            args=chromium_args)
                try:
                    w, h = (int(v) for v in args.viewport.split("x"))
                    page = browser.new_page(viewport={"width": w, "height": h})
                    page.goto(url, wait_until="domcontentloaded", timeout=60_000)
                    page.wait_for_function(STARTED_JS, timeout=120_000)
                    page.evaluate(FRAMES_JS)
                    started = time.monotonic()
                    all0 = _all_cpu()
                    sim_procs = _tree(proc.pid)
                    browser_procs = [p for p in psutil.process_iter()
                                     if "chromium" in p.name() or "chrome" in p.name()]
                    renderer = _by_name(browser_procs, "--type=renderer")
                    gpu = _by_name(browser_procs, "--type=gpu-process")
                    # The sim's processes have exited when this is read again: not counted.
                    c0 = {"renderer": _cpu_s(renderer), "gpu": _cpu_s(gpu),
                          "browser_all": _cpu_s(browser_procs)}
                    threads0 = _threads(gpu + renderer)
                    if args.autogroup_nice is not None:  # the browser's own session too
                        for bp in gpu + renderer:
                            with contextlib.suppress(OSError):
                                Path(f"/proc/{bp.pid}/autogroup").write_text(
                                    str(args.autogroup_nice))
                        for sp in sim_procs:
                            with contextlib.suppress(OSError):
                                Path(f"/proc/{sp.pid}/autogroup").write_text(
                                    str(args.autogroup_nice))
                    tracing: dict = {"on": False}
                    while proc.poll() is None:
                        asked = time.monotonic()
                        try:
                            state = bytes(page.evaluate(VIEWER_STATE_JS))
                            frames = page.evaluate("() => window.__blimpFrames")
                        except Exception as exc:  # the session ended under us
                            print("evaluate failed:", exc, file=sys.stderr)
                            break
                        answered = time.monotonic()
                        sample_t = newest["t"]
                        times = viewer_times(state)
                        cursor = times.cursor.get("vehicle_time")
                        rng = times.ranges.get("vehicle_time")
                        r: dict = {"wall_s": round(answered - started, 2),
                                   "page_answer_s": round(answered - asked, 3),
                                   "frames": frames,
                                   "newest_sample_s": sample_t,
                                   "cursor_s": None if cursor is None else cursor / 1e9,
                                   "range_max_s": None if rng is None else rng[1] / 1e9}
                        if cursor is not None and sample_t == sample_t:
                            r["lag_s"] = sample_t - cursor / 1e9
                        if rng is not None and sample_t == sample_t:
                            r["ingest_lag_s"] = sample_t - rng[1] / 1e9
                        readings.append(r)
                        if args.trace and not tracing["on"] and r["wall_s"] > args.trace_at_s:
                            browser.start_tracing(page=page, path=args.trace, categories=[
                                "toplevel", "gpu", "viz", "cc", "blink", "v8", "renderer.scheduler",
                                "disabled-by-default-devtools.timeline", "devtools.timeline",
                                "disabled-by-default-gpu.service", "ipc", "mojom"])
                            tracing["on"] = time.monotonic()
                        elif tracing["on"] and time.monotonic() - tracing["on"] > 10:
                            browser.stop_tracing()
                            tracing["on"] = False
                            args.trace = None
                        if args.verbose:
                            print(json.dumps(r), flush=True)
                        time.sleep(max(0.0, 1.0 - (time.monotonic() - asked)))
                    wall = time.monotonic() - started
                    c1 = {"renderer": _cpu_s(renderer), "gpu": _cpu_s(gpu),
                          "browser_all": _cpu_s(browser_procs)}
                    cpu = {k: round((c1[k] - c0[k]) / wall, 2) for k in c0}
                    cpu["top"] = _top(all0, _all_cpu(), wall)
                    cpu["threads"] = _top(threads0, _threads(gpu + renderer), wall)[:8]
                    frames_total = page.evaluate("() => window.__blimpFrames")
                    cpu["frames_per_s"] = round(frames_total / wall, 1)
                    if args.shot:
                        page.screenshot(path=args.shot)
                finally:
                    browser.close()
        proc.wait(60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    summary = {"label": args.label, "session_s": args.session_s, **summarise(readings),
               "cpu_per_wall_s": cpu, "load_before": [round(x, 2) for x in load_before],
               "load_after": [round(x, 2) for x in os.getloadavg()],
               "sim_exit": proc.returncode,
               "live_dropped": re.findall(r"live viewer dropped: (\d+)", "".join(output.lines)),
               "live_messages": re.findall(r"live viewer messages: (\d+ in \d+ s)",
                                           "".join(output.lines))}
    if args.out:
        Path(args.out).write_text(json.dumps({"summary": summary, "argv": argv,
                                              "url_extra": args.url_extra,
                                              "chromium_args": args.chromium_arg,
                                              "readings": readings}, indent=1) + "\n")
    return summary


DEFAULT_CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", required=True)
    ap.add_argument("--session-s", type=float, default=60.0)
    ap.add_argument("--vehicle-id", default="probe")
    ap.add_argument("--viewport", default="1280x720")
    ap.add_argument("--url-extra", default="")
    ap.add_argument("--chromium-arg", action="append", default=None,
                    help="replaces the default flags when given (repeat)")
    ap.add_argument("--extra-chromium-arg", action="append", default=[],
                    help="added to the default flags (repeat)")
    ap.add_argument("--telemetry-set", action="append", default=[])
    ap.add_argument("--sim-arg", action="append", default=[])
    ap.add_argument("--env", action="append", default=[], help="KEY=VALUE for the sim")
    ap.add_argument("--autogroup-nice", type=int)
    ap.add_argument("--join-after-s", type=float, default=0.0)
    ap.add_argument("--trace")
    ap.add_argument("--trace-at-s", type=float, default=20.0)
    ap.add_argument("--out")
    ap.add_argument("--shot")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args()
    args.chromium_arg = (args.chromium_arg or DEFAULT_CHROMIUM_ARGS) + args.extra_chromium_arg
    print(json.dumps(run(args)), flush=True)


if __name__ == "__main__":
    main()
