"""The README's benchmark tables, generated from one `blimp bench all --json FILE` report.

    python -m lab.bench.readme docs/bench/bench.json README.md

replaces what lies between the `<!-- bench:start -->` and `<!-- bench:end -->` markers of the
README with the command, the machine, the load and the figures (every figure with a target, and
the ones the text quotes); the rest of the README is left alone.
"""

from __future__ import annotations

import sys
from pathlib import Path

from lab.bench.figures import format_value
from lab.bench.schema import BenchReport, Figure

START, END = "<!-- bench:start -->", "<!-- bench:end -->"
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


def replace_between_markers(readme: str, body: str) -> str:
    if START not in readme or END not in readme:
        raise ValueError(f"README has no {START} ... {END} markers")
    head, rest = readme.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{body}{END}{tail}"


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m lab.bench.readme REPORT.json README.md", file=sys.stderr)
        return 2
    report = BenchReport.model_validate_json(Path(argv[0]).read_text())
    readme = Path(argv[1])
    readme.write_text(replace_between_markers(readme.read_text(), section(report)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
