"""The experiment's markdown tables: cell formatting, the target, turn and sweep rows, and
summary.md (the compact tables the README quotes, generated so that no number is copied by hand).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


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
    ("median_opposing_torque_share", "yaw torque against stick", "%"),
    ("median_opposing_torque_light_share", "(any stick > 0.05)", "%"),
    ("median_idle_while_steady_share", "idle while steady", "%"),
    ("median_idle_while_steady_own_map_share", "(vs own map)", "%"),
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
    ("median_opposing_torque_share", "yaw torque against stick", "%"),
    ("median_opposing_torque_light_share", "(any stick > 0.05)", "%"),
    ("median_idle_while_steady_share", "idle while steady", "%"),
)

PARTICIPANT_COLUMNS = (
    ("median_time_to_pass_s", "time s", 1), ("median_rms_omega_y_rad_s", "RMS wy", 3),
    ("median_release_pitch_swing_deg", "release swing deg", 3),
    ("median_opposing_torque_share", "against stick", "%"),
    ("median_opposing_torque_light_share", "(> 0.05)", "%"),
    ("median_idle_while_steady_share", "idle steady", "%"),
)


def participant_rows(modes: dict[str, Any]) -> list[str]:
    """One row per variant and participant: rings and the participant's medians."""
    lines = ["| variant | participant | rings | " + " | ".join(h for _, h, _ in
                                                          PARTICIPANT_COLUMNS) + " |",
             "|---|---|---|" + "---|" * len(PARTICIPANT_COLUMNS)]
    for mode, m in modes.items():
        for p, row in m.get("participants", {}).items():
            lines.append(f"| {mode} | {p} | {row['passes']}/{row['runs']} | " + " | ".join(
                _pct(row.get(k), 1) if d == "%" else _fmt(row.get(k), d)
                for k, _, d in PARTICIPANT_COLUMNS) + " |")
    return lines


def write_summary(path: Path, agg: dict[str, Any], turns: dict[str, Any] | None, command: str,
                  wall_s: float | None, load: str | None, flights: int) -> Path:
    """The compact tables the README quotes, generated so that no number is copied by hand."""
    kinds = list(agg["kinds"])
    lines = [f"<!-- generated by `{command}`: {flights} crossing flights"
             + (f", {wall_s:.0f} s" if wall_s is not None else "")
             + (f", {load}" if load else "") + " -->", ""]
    goal_names: list[str] = []
    goals: dict[str, dict[str, dict[str, Any]]] = {}
    for kind in kinds:
        for t in agg["kinds"][kind].get("goals", []):
            if t["name"] not in goals:
                goal_names.append(t["name"])
            goals.setdefault(t["name"], {})[kind] = t
    if goal_names:
        lines += [f"Goals of `{agg['candidate']}` against MANUAL and CONTINUOUS, per pilot kind "
                  "(notes: the worst participant):", "",
                  "| goal | target | " + " | ".join(f"`{k}`" for k in kinds) + " |",
                  "|---|---|" + "---|" * len(kinds)]
        for name in goal_names:
            row = goals[name]
            goal = next(iter(row.values()))["target"]
            cells = [("-" if k not in row else
                      f"{_fmt(row[k]['measured'])} {row[k]['status']} ({_md(row[k]['note'])})")
                     for k in kinds]
            lines.append(f"| {_md(name)} | {_md(goal)} | " + " | ".join(cells) + " |")
        lines.append("")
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
        lines += [f"Per participant, `{kind}` pilot (medians over its flights):", "",
                  *participant_rows(agg["kinds"][kind]["modes"]), ""]
    if turns:
        for kind in ("discrete", "analog"):
            if any(kind in v for v in turns.values()):
                lines += [f"Turn authority, `{kind}` sticks (surge 0.4, yaw held 4 s; heading "
                          "change over the hold / steady rate over its last second; medians "
                          "over seeds; release: all sticks centred after the full-stick hold, "
                          "worst seed, 3 s later):", "", *turn_rows(turns, kind), ""]
    path.write_text("\n".join(lines) + "\n")
    return path
