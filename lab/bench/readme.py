"""The README's benchmark tables, generated from one `blimp bench all --json FILE` report.

    python -m lab.bench.readme docs/bench/bench.json README.md

replaces what lies between the `<!-- bench:start -->` and `<!-- bench:end -->` markers of the
README with the command, the machine, the load and the figures (every figure with a target, and
the ones the text quotes); the rest of the README is left alone. A report of `blimp bench rt`
alone fills the `<!-- bench-rt:start -->` ... `<!-- bench-rt:end -->` table instead.
"""

from __future__ import annotations

import sys
from pathlib import Path

from lab.bench.figures import format_value
from lab.bench.schema import BenchReport, Figure

START, END = "<!-- bench:start -->", "<!-- bench:end -->"
RT_START, RT_END = "<!-- bench-rt:start -->", "<!-- bench-rt:end -->"
"""`blimp bench rt` has its own table (a report of that group alone goes there): the two
conditions side by side, per rate."""
RT_ROWS = (
    ("control loop period deviation p50", "control_{r}hz_dev_p50_ms"),
    ("control loop period deviation p99", "control_{r}hz_dev_p99_ms"),
    ("control loop period deviation max", "control_{r}hz_dev_max_ms"),
    ("IMU period deviation p50", "imu_{r}hz_dev_p50_ms"),
    ("IMU period deviation p99", "imu_{r}hz_dev_p99_ms"),
    ("IMU period deviation max", "imu_{r}hz_dev_max_ms"),
    ("pilot event -> motor command p50", "ours_{r}hz_p50_ms"),
    ("pilot event -> motor command p99", "ours_{r}hz_p99_ms"),
    ("raw zenoh echo p50 (same router, same hogs)", "raw_echo_{r}hz_p50_ms"),
    ("raw zenoh echo p99", "raw_echo_{r}hz_p99_ms"),
    ("pilot -> motor / raw echo, p50", "ratio_{r}hz_p50"),
    ("pilot -> motor / raw echo, p99", "ratio_{r}hz_p99"),
    ("pilot events without their command", "events_lost_{r}hz"),
    ("CPU of the router, % of one core", "cpu_{r}hz_router"),
    ("CPU of the driver, % of one core", "cpu_{r}hz_driver"),
    ("CPU of the controller, % of one core", "cpu_{r}hz_controller"),
    ("floor in Python: a bare loop's period deviation p99", "bare_loop_{r}hz_p99_ms"),
    ("floor on this kernel: cyclictest (C) wake-up latency p99", "compiled_loop_{r}hz_p99_ms"),
)
QUOTED = (
    "latency.peers.ours_p50_ms", "latency.peers.raw_echo_p50_ms",
    "latency.peers.raw_mailbox_echo_p50_ms", "latency.peers.raw_one_way_p50_ms",
    "latency.peers.inner_p50_ms", "latency.peers.ratio_p99",
    "latency.router.ours_p50_ms", "latency.router.raw_echo_p50_ms",
    "latency.router.raw_mailbox_echo_p50_ms", "latency.router.raw_one_way_p50_ms",
    "latency.router.inner_p50_ms", "latency.router.ratio_p99",
    "latency.peers.added_ms", "latency.router.added_ms",
    "latency.peers.share_handoff", "latency.peers.share_inner", "latency.peers.share_python",
    "latency.python_work_us",
    "loop.step_assist_p99_us", "loop.controller_inner_100hz_p50_us",
    "loop.control_100hz_dev_p50_ms", "loop.control_200hz_dev_p50_ms",
    "loop.cpu_100hz_driver", "loop.cpu_100hz_controller", "loop.cpu_100hz_pilot",
    "loop.cpu_100hz_telemetry",
    "sim.one_blimp_step_us", "sim.lockstep_cycle_mean_ms", "sim.lockstep_cpu_ms_per_cycle",
    "sim.lockstep_hop_ms",
    "telemetry.v1_offered_msg_s", "telemetry.v1_held_msg_s", "telemetry.v1_imu_lag_p50_ms",
    "telemetry.v1_imu_lag_p99_ms", "telemetry.v2_offered_msg_s", "telemetry.v2_held_msg_s",
    "telemetry.v2_imu_lag_p99_ms", "telemetry.v8_offered_msg_s", "telemetry.v8_held_msg_s",
    "telemetry.v8_imu_lag_p99_ms", "telemetry.v8_cpu",
    "soak.minutes", "soak.driver_rss_start_mb", "soak.controller_rss_start_mb",
    "soak.pilot_rss_start_mb", "soak.telemetry_rss_start_mb", "soak.telemetry_rss_end_mb",
    "soak.msgs.imu", "soak.msgs.motors/command",
)


def _row(f: Figure) -> str:
    value = format_value(f.value) + (f" {f.unit}" if f.unit and f.unit != "x" else
                                     ("x" if f.unit == "x" else ""))
    target = ""
    if f.target is not None:
        target = f.target.text() + ("x" if f.unit == "x" else (f" {f.unit}" if f.unit else ""))
    verdict = "" if f.met is None else ("met" if f.met else "**missed**")
    return f"| {f.label} | {value} | {target} | {verdict} | {f.load_1min:.1f} |"


def section(report: BenchReport) -> str:
    m = report.machine
    pkgs = ", ".join(f"{k} {v}" for k, v in m.packages.items())
    lines = [
        f"Generated from `{report.command}` (commit `{(report.git_commit or '?')[:10]}`, "
        f"{report.started_utc} to {report.finished_utc}; the JSON is "
        "[docs/bench/bench.json](docs/bench/bench.json), its schema "
        "[docs/bench/bench.schema.json](docs/bench/bench.schema.json)).",
        f"Machine: {m.cores} cores ({m.cpu_model}), {m.memory_bytes / 2**30:.0f} GiB, "
        f"{m.python}; {pkgs}. Load average (1, 5, 15 min) {m.load_start[0]:.2f} "
        f"{m.load_start[1]:.2f} {m.load_start[2]:.2f} at the start, {m.load_end[0]:.2f} "
        f"{m.load_end[1]:.2f} {m.load_end[2]:.2f} at the end: other work shared the machine, so "
        "read the ratios first (each is measured side by side in one run); the last column is "
        "the 1-minute load when each figure's run began.",
        "",
    ]
    for group in report.groups:
        rows = [f for f in group.figures if f.target is not None or f.key in QUOTED]
        lines.append(f"**{group.group}** ({group.wall_s:.0f} s)" +
                     (f" error: {group.error}" if group.error else ""))
        lines.append("")
        lines.append("| figure | measured | target | verdict | load |")
        lines.append("|---|---|---|---|---|")
        lines += [_row(f) for f in rows]
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _cell(f: Figure | None) -> str:
    if f is None:
        return "n/a"
    value = format_value(f.value) + ("x" if f.unit == "x" else (f" {f.unit}" if f.unit else ""))
    if f.met is not None:
        value += f" ({f.target.text() if f.target else ''}: {'met' if f.met else '**missed**'})"
    return value


def rt_section(report: BenchReport, json_name: str) -> str:
    """The rt group's figures, default scheduling and the units' settings side by side."""
    (group,) = [g for g in report.groups if g.group == "rt"]
    figures = report.figures()
    m, d = report.machine, group.details
    runs = d.get("runs", {})
    lines = [
        f"Generated from `{report.command}` (commit `{(report.git_commit or '?')[:10]}`, "
        f"{report.started_utc} to {report.finished_utc}; the JSON is [{json_name}]({json_name})).",
        f"Machine: {m.cores} cores ({m.cpu_model}), {m.python}, {m.platform}; load average "
        f"{m.load_start[0]:.2f} at the start, {m.load_end[0]:.2f} at the end (other work shared "
        f"the machine). {d.get('hogs')} busy-looping processes beside the services; "
        f"{d.get('seconds'):g} s per condition and rate. The units' settings: "
        + "; ".join(f"{n}: {u}" for n, u in d.get("units", {}).items()) + ".",
        "",
    ]
    for rate in (100, 200):
        loads = [runs.get(f"{c}_{rate}hz", {}).get("load_start", [float("nan")])[0]
                 for c in ("default", "units")]
        lines += [f"**{rate} Hz** (1-minute load at the start of each run: "
                  f"{loads[0]:.1f} and {loads[1]:.1f})", "",
                  "| figure | default scheduling, `--realtime off` | the units' settings |",
                  "|---|---|---|"]
        for label, key in RT_ROWS:
            cells = [_cell(figures.get(f"rt.{c}.{key.format(r=rate)}"))
                     for c in ("default", "units")]
            lines.append(f"| {label} | {cells[0]} | {cells[1]} |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def replace_between_markers(readme: str, body: str, start: str = START, end: str = END) -> str:
    if start not in readme or end not in readme:
        raise ValueError(f"README has no {start} ... {end} markers")
    head, rest = readme.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{body}{end}{tail}"


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m lab.bench.readme REPORT.json README.md", file=sys.stderr)
        return 2
    report = BenchReport.model_validate_json(Path(argv[0]).read_text())
    readme = Path(argv[1])
    if [g.group for g in report.groups] == ["rt"]:
        name = Path(argv[0]).as_posix()
        readme.write_text(replace_between_markers(readme.read_text(), rt_section(report, name),
                                                  RT_START, RT_END))
        return 0
    readme.write_text(replace_between_markers(readme.read_text(), section(report)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
