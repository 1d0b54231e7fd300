"""Write the experiment's results: tables with their rules, the paper's two figures, recordings.

Writes to the results folder: metrics.csv (one row per crossing flight), metrics.json (config,
command, wall time, runs, aggregates, manoeuvres), metrics.md (the rules of every measure, then
per pilot kind the issue's targets as measured / goal / met or MISSED, the per-variant and the
comparison tables; the turn-authority and sweep tables), omega_z.png and omega_y.png (per pilot
kind: participants in rows, seed 0) and, when enabled, runs/<name>.rrd per flight.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from schemas.common import Mode
from services.experiment.crossing import PHASE_NAMES, CrossingConfig, FlightLog, participant_name
from services.experiment.metrics import (
    AUTO_ACTION_TOL,
    FAST_TURN_RAD_S,
    HUMAN_WINDOW_S,
    PERCEPTION_THRESHOLD_RAD_S,
    RELEASE_SETTLE_S,
    STICK_EVENT_NORM,
    STICK_SMOOTHING_S,
    STOP_ALLOWANCE_S,
    SWING_PERIOD_S,
    RunMetrics,
    aggregate,
)
from services.experiment.variants import VARIANTS

COLOURS = {"manual": "tab:red", "assist": "tab:blue", "continuous": "tab:green",
           "assist_rate": "tab:purple"}
EXTRA_COLOURS = ("tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def colour(label: str) -> str:
    if label in COLOURS:
        return COLOURS[label]
    return EXTRA_COLOURS[sorted(VARIANTS).index(label) % len(EXTRA_COLOURS)]


RULES = f"""## How every measure is defined, and its limits

- **Spans.** *piloted* = arming to the ring pass (the paper's figures); *whole* = arming to the
  end, which includes the release: the pilot lets go at its first decision that sees the pass
  (<= 0.76 s after it) and the flight goes on to 6 s after the pass. omega = the plant's true
  body rates (omega_z = r, omega_y = q). Limit: a flight that never passes has no release.
- **Oscillating part of omega_z**: omega_z minus its centred {SWING_PERIOD_S} s moving average
  (one free-swing period). Limit: it also keeps the fast part of a commanded turn's start and
  stop, so it is a bound on the oscillation, not the oscillation alone.
- **Release**: {RELEASE_SETTLE_S:g} s after the pilot lets go, over one swing period
  ({SWING_PERIOD_S} s): *pitch swing* = half the truth pitch's peak-to-peak, *|omega_z|* = its
  maximum. Worst run reported (median beside it). Limit: the release comes from wherever the
  pass left the blimp (speed and turn differ per flight); the held-turn manoeuvre gives a
  controlled release too.
- **Peak |omega_z| target**: over the piloted samples whose yaw stick asks for less than
  {FAST_TURN_RAD_S} rad/s under the variant's own stick map (full-stick rate x stick; MANUAL's
  and ASSIST's torque maps ask for 0, so every sample counts). Limits: it trusts the variant's
  documented full-stick rate, and it is sample by sample: a turn the stick asked for a moment
  ago cannot stop at once, so the sample after a stick drops counts. Beside it (in the target's
  note, a diagnostic): the peak over the samples where the stick has asked for less for at
  least {STOP_ALLOWANCE_S:g} s (the physical stop from 0.5 rad/s at 0.71 rad/s^2, plus the
  motor lag).
- **Human windows** (the same for every variant; the {HUMAN_WINDOW_S * 1000:.0f} ms after an
  event): *pilot* = the synthetic pilot's own intention events: the arm press, each decision
  whose intended sticks moved >= 0.1 on some axis from its last intention, and the release.
  This is ground truth of intention and knows nothing of the controller. Limits: with the
  analog hand a decided move takes ~0.3 s to reach the stick (50 % after ~0.17 s), so a
  controller that waits to see the stick move has less of its window left; moves < 0.1 are not
  intentions by this rule. *sticks* = the experiment's own detector on the logged, mapped
  sticks: their centred {STICK_SMOOTHING_S * 1000:.0f} ms running median moving >=
  {STICK_EVENT_NORM} on some axis from its value at the last event, or arming. Limits: drift, a
  hand's smooth move and a sweep fire it every {STICK_EVENT_NORM} of travel (so a moving stick
  keeps its window open), tremor peaks rarely; it is not the controller's detector.
- **Automatic action**: per armed step, the sum over the six motors of |throttle -
  rest_throttle|, where rest_throttle is the same variant flown on the same pilot stream with
  its IMU reading a vehicle at rest (level, no rotation): what the law does with the sticks alone
  through its own fixed stick map. A step with a sum > {AUTO_ACTION_TOL:g} acts; *outside* =
  share of the amount (or of the acting steps) outside every human window, over the whole span.
  Limits: an integrator the at-rest twin winds up on a constant error (a pitch target it never
  reaches) counts as action wherever the two differ, which inflates the amount inside windows
  and of always-on laws; step shares do not weigh size. *differs from MANUAL* (the old measure)
  also counts a variant's different stick map as action; kept for reference only. *law's own
  report* = the share, by amount, of the state-dependent demand the law itself reports
  (Demand.automatic_*, normalised by full authority) outside the pilot windows: the
  controller's own definition, shown as a cross-check of the independent measure, never used
  for a target. The at-rest twin also over-counts for rate laws: the twin sees omega_z = 0
  while the law's reference rate is not 0, so its feedback pushes where the real one, tracking,
  is quiet; the law's own report has no such bias but is not independent.
- **Windows** (the controller's own labels, so claims about its own mechanism): a window = a run
  of non-IDLE steps with one window count. *stabilising runs* = the window has >= 1 STABILISING
  step. *ends near the commanded rate* = |omega_z - r_cmd| < {PERCEPTION_THRESHOLD_RAD_S} rad/s
  at the first sample after the window (r_cmd = the yaw stick x the variant's full-stick rate,
  0 for torque maps). Limit: a law without windows has none (n/a).
- **Stabiliser delivered**: its commanded torque through the motors' 50 ms first-order lag;
  share outside STABILISING and outside the pilot windows.
- **Ratios** (a / b): medians over the (pilot kind, participant, seed) pairs flown by both; ring
  time ratios only over pairs that both passed. Nothing was tuned to meet a target; every target
  is reported as measured, and a miss says MISSED.
- **Turn authority** (scripted, manoeuvres.py): surge 0.4, the yaw stick held 4 s at 0.3 / 0.6 /
  1.0; heading change over the hold, steady rate = mean omega_z over its last second; then all
  sticks centred 5 s (release measures as above). `discrete` = the exact script, `analog` = the
  script as a hand's targets (lag, tremor, drift).
- **Stick sweep** (scripted): surge 0.4, the yaw stick a 0.6 chirp 0.1 -> 1.0 Hz over 12 s.
"""


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.{digits}f}"
    return str(v)


def _pct(v: Any, digits: int = 0) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else \
        f"{100 * v:.{digits}f} %"


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _json_safe(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    return x


MODE_COLUMNS = (
    ("runs", "runs", None), ("passes", "passes", None),
    ("median_time_to_pass_s", "t pass s", 1),
    ("median_rms_omega_z_rad_s", "RMS wz", 3), ("median_osc_rms_omega_z_rad_s", "osc RMS wz", 3),
    ("max_peak_omega_z_rad_s", "max peak wz", 3),
    ("median_rms_omega_y_rad_s", "RMS wy", 3),
    ("median_whole_rms_omega_z_rad_s", "whole RMS wz", 3),
    ("median_whole_osc_rms_omega_z_rad_s", "whole osc RMS wz", 3),
    ("median_whole_rms_omega_y_rad_s", "whole RMS wy", 3),
    ("median_release_pitch_swing_deg", "release swing deg (max)", 3),
    ("median_release_max_omega_z_rad_s", "release wz (max)", 3),
    ("median_mean_abs_yaw_stick_norm", "mean \\|yaw stick\\|", 3),
    ("windows_per_s", "windows/s", 1), ("windows_with_stabilising_share", "win with STAB", "%"),
    ("windows_end_near_command_share", "win end near r_cmd", "%"),
    ("median_armed_time_idle_share", "IDLE share", "%"),
    ("pilot_events_per_s", "pilot events/s", 1), ("stick_events_per_s", "stick events/s", 1),
    ("median_armed_time_in_pilot_window_share", "armed in pilot win", "%"),
    ("median_auto_outside_pilot_window_share", "auto outside pilot win", "%"),
    ("median_auto_outside_pilot_window_steps_share", "(steps)", "%"),
    ("median_auto_outside_stick_window_share", "auto outside stick win", "%"),
    ("median_differs_from_manual_outside_stick_window_steps_share", "differs from MANUAL outside",
     "%"),
    ("median_self_reported_auto_outside_pilot_window_share", "law's own report outside", "%"),
)


def _cell(s: dict[str, Any], key: str, digits: Any) -> str:
    v = s.get(key)
    if key == "median_release_pitch_swing_deg":
        return f"{_fmt(v)} ({_fmt(s.get('max_release_pitch_swing_deg'))})"
    if key == "median_release_max_omega_z_rad_s":
        return f"{_fmt(v)} ({_fmt(s.get('max_release_max_omega_z_rad_s'))})"
    if digits == "%":
        return _pct(v, 1)
    return _fmt(v, digits) if digits is not None else _fmt(v)


def target_rows(targets: list[dict[str, Any]]) -> list[str]:
    lines = ["| target | measured | goal | | note |", "|---|---|---|---|---|"]
    for t in targets:
        lines.append(f"| {_md(t['name'])} | {_fmt(t['measured'])} | {_md(t['target'])} | "
                     f"{t['status']} | {_md(t['note'])} |")
    return lines


def turn_rows(turns: dict[str, Any], stick_kind: str) -> list[str]:
    lines = ["| mode | yaw 0.3: heading deg / steady rad/s | yaw 0.6 | yaw 1.0 | "
             "after release (from 1.0): swing deg / \\|wz\\| |", "|---|---|---|---|---|"]
    for label, kinds in turns.items():
        row = kinds.get(stick_kind)
        if not row:
            continue
        cells = []
        for level in ("0.3", "0.6", "1.0"):
            c = row.get(level)
            cells.append("-" if c is None else
                         f"{_fmt(c['median_heading_change_deg'], 0)} / "
                         f"{_fmt(c['median_steady_rate_rad_s'])}")
        full = row.get("1.0") or {}
        cells.append(f"{_fmt(full.get('max_release_pitch_swing_deg'), 2)} / "
                     f"{_fmt(full.get('max_release_max_omega_z_rad_s'))}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def sweep_rows(sweeps: dict[str, Any], stick_kind: str) -> list[str]:
    lines = ["| mode | windows/s | win with STAB | RMS wy | RMS wz | peak wz | wz lag s | "
             "auto outside stick win |", "|---|---|---|---|---|---|---|---|"]
    for label, kinds in sweeps.items():
        s = kinds.get(stick_kind)
        if not s:
            continue
        lines.append(
            f"| {label} | {_fmt(s['median_windows_per_s'], 1)} | "
            f"{_pct(s['median_windows_with_stabilising_share'], 0)} | "
            f"{_fmt(s['median_rms_omega_y_rad_s'])} | {_fmt(s['median_rms_omega_z_rad_s'])} | "
            f"{_fmt(s['median_peak_omega_z_rad_s'])} | {_fmt(s['median_omega_z_lag_s'], 2)} | "
            f"{_pct(s['median_auto_outside_stick_window_share'], 1)} |")
    return lines


def write_tables(out: Path, config: CrossingConfig, runs: list[RunMetrics], transport: str,
                 command: str, wall_s: float | None = None,
                 turns: dict[str, Any] | None = None, sweeps: dict[str, Any] | None = None,
                 candidate: str | None = None, load: str | None = None) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    rows = [r.as_dict() for r in runs]
    with (out / "metrics.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    agg = aggregate(runs, candidate, turns=turns)
    (out / "metrics.json").write_text(json.dumps(_json_safe({
        "config": config.model_dump(mode="json"), "transport": transport, "command": command,
        "wall_time_s": wall_s, "load": load, "runs": rows, "aggregate": agg,
        "turn_authority": turns, "stick_sweep": sweeps}), indent=2) + "\n")
    variants = ", ".join(f"`{m}` ({VARIANTS[m].mode.value}"
                         + (f", {dict(VARIANTS[m].params)}" if VARIANTS[m].params else "")
                         + f": {VARIANTS[m].description})" for m in config.modes)
    lines = [
        "# Ring-crossing experiment (simulation)", "",
        f"Command: `{command}`  ",
        f"Transport: {transport}; {len(config.pilot_kinds)} pilot kinds x "
        f"{len(config.participants)} participants x {len(config.modes)} variants x "
        f"{config.seeds} seeds = {len(runs)} crossing flights"
        + (f"; wall time {wall_s:.0f} s" if wall_s is not None else "")
        + (f" (load: {load})" if load else "") + ".  ",
        f"Variants: {variants}.  ",
        f"Ring: centre {tuple(config.ring_centre_ned_m)} m NED, radius {config.ring_radius_m} m; "
        f"start {tuple(config.start_ned_m)}, yaw {config.start_yaw_rad}; max flight "
        f"{config.max_flight_s:.0f} s, stop {config.stop_after_pass_s:g} s after the pass.  ",
        "Pilots: services/pilot/kinds.py (`discrete`, `analog`, `analog-no-persistence`), the "
        "same in every variant; plant seed = run seed, pilot seed = 1000 * participant + seed. "
        f"Targets judge `{agg['candidate']}` (the default assisted mode).", "",
        RULES,
    ]
    for kind, block in agg["kinds"].items():
        lines += [f"## Pilot kind `{kind}`", ""]
        if block["targets"]:
            lines += [f"### Targets ({agg['candidate']})", "", *target_rows(block["targets"]), ""]
        lines += ["### Per variant (medians over participants and seeds; max where marked)", "",
                  "| variant | " + " | ".join(h for _, h, _ in MODE_COLUMNS) + " |",
                  "|" + "---|" * (len(MODE_COLUMNS) + 1)]
        for mode, s in block["modes"].items():
            lines.append(f"| {mode} | " + " | ".join(_cell(s, k, d) for k, _, d in MODE_COLUMNS)
                         + " |")
        lines += ["", "### Comparisons (a / b, medians over pairs)", "",
                  "| a / b | pairs | RMS wz | osc RMS wz | RMS wy | whole RMS wz | whole RMS wy | "
                  "passes a / b | a passes every b ring | time ratio median (max) | "
                  "a faster | a lower RMS wy |", "|" + "---|" * 12]
        for key, c in block["comparisons"].items():
            a, b = key.split("_vs_")
            lines.append(
                f"| {a} / {b} | {c['pairs']} | {_fmt(c['median_rms_omega_z_rad_s_ratio'])} | "
                f"{_fmt(c['median_osc_rms_omega_z_rad_s_ratio'])} | "
                f"{_fmt(c['median_rms_omega_y_rad_s_ratio'])} | "
                f"{_fmt(c['median_whole_rms_omega_z_rad_s_ratio'])} | "
                f"{_fmt(c['median_whole_rms_omega_y_rad_s_ratio'])} | "
                f"{c['passes']} / {c['baseline_passes']} | {_fmt(c['passes_every_baseline_ring'])}"
                f" | {_fmt(c['median_time_ratio'], 2)} ({_fmt(c['max_time_ratio'], 2)}) | "
                f"{c['faster_pairs']} of {c['timed_pairs']} | "
                f"{c['omega_y_better_pairs']} of {c['pairs']} |")
        lines.append("")
    if turns:
        for kind in ("discrete", "analog"):
            if any(kind in v for v in turns.values()):
                lines += [f"## Turn authority (`{kind}` sticks; medians over seeds)", "",
                          *turn_rows(turns, kind), ""]
    if sweeps:
        for kind in ("discrete", "analog"):
            if any(kind in v for v in sweeps.values()):
                lines += [f"## Stick sweep (`{kind}` sticks; medians over seeds)", "",
                          *sweep_rows(sweeps, kind), ""]
    lines += ["Per flight: metrics.csv / metrics.json."]
    (out / "metrics.md").write_text("\n".join(lines) + "\n")
    write_summary(out / "summary.md", agg, turns, command, wall_s, load, len(runs))
    return agg


SUMMARY_COLUMNS = (
    ("passes", "rings", None), ("median_time_to_pass_s", "ring time s", 1),
    ("median_rms_omega_y_rad_s", "RMS wy", 3), ("median_rms_omega_z_rad_s", "RMS wz", 3),
    ("median_osc_rms_omega_z_rad_s", "osc RMS wz", 3),
    ("median_release_pitch_swing_deg", "release swing deg median (max)", 3),
    ("median_release_max_omega_z_rad_s", "release \\|wz\\| median (max)", 3),
    ("windows_with_stabilising_share", "windows with STAB", "%"),
    ("median_armed_time_idle_share", "IDLE share", "%"),
    ("median_auto_outside_pilot_window_share", "auto outside pilot win", "%"),
    ("median_self_reported_auto_outside_pilot_window_share", "(law's own report)", "%"),
)


def write_summary(path: Path, agg: dict[str, Any], turns: dict[str, Any] | None, command: str,
                  wall_s: float | None, load: str | None, flights: int) -> Path:
    """The compact tables the README quotes, generated so that no number is copied by hand."""
    kinds = list(agg["kinds"])
    lines = [f"<!-- generated by `{command}`: {flights} crossing flights"
             + (f", {wall_s:.0f} s" if wall_s is not None else "")
             + (f", {load}" if load else "") + " -->", ""]
    names: list[str] = []
    by: dict[str, dict[str, dict[str, Any]]] = {}
    for kind in kinds:
        for t in agg["kinds"][kind]["targets"]:
            if t["name"] not in by:
                names.append(t["name"])
            by.setdefault(t["name"], {})[kind] = t
    if names:
        lines += [f"Targets of `{agg['candidate']}` (the default mode), per pilot kind:", "",
                  "| target | goal | " + " | ".join(f"`{k}`" for k in kinds) + " |",
                  "|---|---|" + "---|" * len(kinds)]
        for name in names:
            row = by[name]
            goal = next(iter(row.values()))["target"]
            cells = [("-" if k not in row else
                      f"{_fmt(row[k]['measured'])} {row[k]['status']}") for k in kinds]
            lines.append(f"| {_md(name)} | {_md(goal)} | " + " | ".join(cells) + " |")
        lines.append("")
    for kind in kinds:
        lines += [f"Per variant, `{kind}` pilot (medians over participants and seeds):", "",
                  "| variant | " + " | ".join(h for _, h, _ in SUMMARY_COLUMNS) + " |",
                  "|---|" + "---|" * len(SUMMARY_COLUMNS)]
        for mode, m in agg["kinds"][kind]["modes"].items():
            lines.append(f"| {mode} | " + " | ".join(
                f"{m['passes']}/{m['runs']}" if k == "passes" else _cell(m, k, d)
                for k, _, d in SUMMARY_COLUMNS) + " |")
        lines.append("")
    if turns:
        for kind in ("discrete", "analog"):
            if any(kind in v for v in turns.values()):
                lines += [f"Turn authority, `{kind}` sticks (surge 0.4, yaw held 4 s; heading "
                          "change over the hold / steady rate over its last second; medians "
                          "over seeds; release: all sticks centred after the full-stick hold, "
                          "worst seed, 3 s later):", "", *turn_rows(turns, kind), ""]
    path.write_text("\n".join(lines) + "\n")
    return path


def plot_rates(out: Path, logs: list[FlightLog], seed: int = 0) -> list[Path]:
    """omega_z.png and omega_y.png like the paper's figures: a row per participant (per pilot
    kind: omega_z-<kind>.png for the kinds other than discrete), every variant flown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    for kind in dict.fromkeys(lg.pilot_kind for lg in logs):
        chosen = [lg for lg in logs if lg.seed == seed and lg.pilot_kind == kind]
        participants = sorted({lg.participant for lg in chosen})
        if not participants:
            continue
        suffix = "" if kind == "discrete" else f"-{kind}"
        for axis, symbol, fname in ((2, r"$\omega_z^b$", f"omega_z{suffix}.png"),
                                    (1, r"$\omega_y^b$", f"omega_y{suffix}.png")):
            fig, axes = plt.subplots(len(participants), 1, figsize=(9, 2.6 * len(participants)),
                                     sharex=True, squeeze=False)
            for row, p in enumerate(participants):
                ax = axes[row][0]
                for lg in chosen:
                    if lg.participant != p:
                        continue
                    style = "--" if lg.mode is Mode.CONTINUOUS else "-"
                    ax.plot(lg.t, lg.rate[:, axis], style, color=colour(lg.label),
                            lw=0.8 if lg.mode is Mode.CONTINUOUS else 1.0, label=lg.label,
                            alpha=0.9)
                    if lg.passed_t_s is not None:
                        ax.axvline(lg.passed_t_s, color=colour(lg.label), lw=0.6, ls=":")
                ax.axhline(0.0, color="k", lw=0.4)
                ax.set_ylabel(f"{symbol} (rad/s)")
                ax.set_title(f"Participant {p} ({participant_name(p)}), {kind} pilot, seed {seed}",
                             fontsize=9)
                ax.grid(alpha=0.3)
                if row == 0:
                    ax.legend(fontsize=7, loc="upper right")
            axes[-1][0].set_xlabel("time (s); dotted: ring passed")
            fig.suptitle(f"{symbol} of the blimp during the crossing experiment (simulation)")
            fig.tight_layout()
            path = out / fname
            fig.savefig(path, dpi=120)
            plt.close(fig)
            paths.append(path)
    return paths


def write_rerun(path: Path, log: FlightLog) -> Path:
    """One flight as a Rerun recording (scalars, window phase, trajectory, ring)."""
    import rerun as rr

    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("blimp-crossing", recording_id=log.name)
    rec.save(str(path))
    times = [rr.TimeColumn("vehicle_time", duration=log.t)]
    base = f"experiment/{log.name}"
    series = {
        "omega_z": log.rate[:, 2], "omega_y": log.rate[:, 1], "omega_x": log.rate[:, 0],
        "yaw_deg": np.degrees(log.yaw), "stick/surge": log.sticks[:, 0],
        "stick/yaw": log.sticks[:, 3], "stick/heave": log.sticks[:, 2],
        "stick/sway": log.sticks[:, 1], "stabiliser_torque": log.stabiliser_torque,
        "window_phase_code": log.phase.astype(float),
        "automatic_action": np.sum(np.abs(log.throttle - (
            log.rest_throttle if log.rest_throttle is not None else log.manual_throttle)),
            axis=1),
    }
    for name, values in series.items():
        rec.send_columns(f"{base}/{name}", indexes=times,
                         columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))
    for i in range(6):
        rec.send_columns(f"{base}/throttle/{i}", indexes=times,
                         columns=rr.Scalars.columns(scalars=log.throttle[:, i]))
    rec.send_columns(f"{base}/window_phase", indexes=times,
                     columns=rr.TextLog.columns(text=[PHASE_NAMES[int(c)] for c in log.phase]))
    rec.log("world/path", rr.LineStrips3D([log.position]), static=True)
    ring = log.ring
    try:
        from dashboards.entities import log_ring

        log_ring(rec, ring.centre_ned_m, ring.radius_m, normal_ned=ring.normal_ned)
    except Exception:  # noqa: BLE001 - the dashboard helper is optional
        rec.log("world/rings/target", rr.Points3D([ring.centre_ned_m], radii=[ring.radius_m]),
                static=True)
    rec.flush()
    rec.disconnect()
    return path
