"""Run the crossing experiment and write its results: tables, the paper's two figures, recordings.

Writes to the results folder: metrics.csv / metrics.json / metrics.md (per run + aggregates and
the issue's targets, PASS/MISS as measured), omega_z.png and omega_y.png (participants in rows,
ASSIST vs MANUAL, CONTINUOUS dashed, seed 0) and, when enabled, runs/<name>.rrd per flight.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from schemas.common import Mode
from services.experiment.crossing import (
    PHASE_NAMES,
    CrossingConfig,
    FlightLog,
    participant_name,
    run_flight,
)
from services.experiment.metrics import RunMetrics, aggregate, run_metrics, targets

COLOURS = {"manual": "tab:red", "assist": "tab:blue", "continuous": "tab:green",
           "assist_rate": "tab:purple"}


def run_experiment(config: CrossingConfig, transport: str = "inprocess",
                   progress: Callable[[str], None] | None = None,
                   keep_logs: bool = True) -> tuple[list[RunMetrics], list[FlightLog]]:
    """Every (participant, mode, seed) flight; returns metrics and (optionally) the logs."""
    params = config.controller_params_obj()
    runs: list[RunMetrics] = []
    logs: list[FlightLog] = []
    for participant in config.participants:
        for seed in range(config.seeds):
            for mode in config.modes:
                log = run_flight(config, participant, mode, seed, transport)
                runs.append(run_metrics(log, params=params))
                if keep_logs:
                    logs.append(log)
                if progress is not None:
                    progress(log.name)
    return runs, logs


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.{digits}f}"
    return str(v)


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


RUN_COLUMNS = (
    ("participant_name", "participant"), ("mode", "mode"), ("seed", "seed"),
    ("passed", "passed"), ("time_to_pass_s", "t pass s"), ("path_length_m", "path m"),
    ("rms_omega_z_rad_s", "RMS wz"), ("peak_omega_z_rad_s", "peak |wz|"),
    ("turning_floor_rad_s", "floor |dpsi|/T"), ("rms_omega_y_rad_s", "RMS wy"),
    ("dominant_omega_y_hz", "f wy Hz"), ("omega_y_swing_band_share", "wy swing-band share"),
    ("windows", "windows"),
    ("windows_end_below_threshold_share", "win end <0.05"),
    ("stabiliser_commanded_outside_stabilising_share", "stab cmd outside STAB"),
    ("stabiliser_delivered_outside_stabilising_share", "stab delivered outside STAB"),
    ("stabiliser_delivered_outside_human_window_share", "stab delivered outside human win"),
    ("human_events", "events"),
    ("armed_time_in_human_window_share", "armed time in human win"),
    ("automatic_action_outside_human_window_share", "auto outside human win"),
    ("automatic_action_outside_phase_label_share", "auto outside own phase label"),
    ("yaw_limit_zero_surge_rad_s", "dwz/100ms @0"),
    ("yaw_limit_mean_surge_rad_s", "dwz/100ms @mean surge"),
    ("windows_end_near_command_share", "win end |wz-r_cmd|<0.05"),
)


def write_tables(out: Path, config: CrossingConfig, runs: list[RunMetrics], transport: str,
                 command: str, wall_s: float | None = None) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    rows = [r.as_dict() for r in runs]
    with (out / "metrics.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    agg = aggregate(runs)
    (out / "metrics.json").write_text(json.dumps(_json_safe({
        "config": config.model_dump(mode="json"), "transport": transport, "command": command,
        "wall_time_s": wall_s, "runs": rows, "aggregate": agg}), indent=2) + "\n")

    lines = [
        "# Ring-crossing experiment (simulation)", "",
        f"Command: `{command}`  ", f"Transport: {transport}; "
        f"{len(config.participants)} participants x {len(config.modes)} modes x "
        f"{config.seeds} seeds = {len(runs)} flights"
        + (f"; wall time {wall_s:.0f} s" if wall_s is not None else "") + ".  ",
        f"Ring: centre {tuple(config.ring_centre_ned_m)} m NED, radius {config.ring_radius_m} m; "
        f"start {tuple(config.start_ned_m)}, yaw {config.start_yaw_rad}; "
        f"max flight {config.max_flight_s:.0f} s, stop {config.stop_after_pass_s:.0f} s after "
        "the pass.", "",
        "Pilot model: services/pilot/synthetic.py (DEFAULT_PARTICIPANTS), the same in every "
        "mode; plant seed = run seed, pilot seed = 1000 * participant + seed. Nothing here was "
        "tuned to meet a target.", "",
        "Every metric spans arming to the ring pass (or the end). omega = true body rates. "
        "`floor` = |heading change| / flight time, the least mean |omega_z| the turn needs. "
        "`dwz/100ms` = the most one 100 ms stabilising phase can change omega_z "
        "(mixer yaw authority / Iz, instant motors) at zero and at the run's mean surge, with "
        "the surge force the mode commands (MANUAL full, the others "
        "planar_authority_fraction of it).", "",
        "Human window (the same in every mode): the T_w = 200 ms after each pilot command "
        "event, found from the logged sticks by the controller's CommandEventDetector (same "
        "threshold and debounce; arming counts as an event), preempted by the next. "
        "Automatic action: a step whose throttle differs (> 1e-6) from a shadow MANUAL "
        "controller's for the same inputs. `auto outside human win` = share of those steps "
        "outside every human window; `armed time in human win` = share of armed time inside "
        "one. `auto outside own phase label` = the old measure by the controller's own IDLE "
        "label (true by construction: CONTINUOUS is always IDLE, ASSIST only acts in a "
        "phase), kept for reference only.", "",
        "Stabiliser: `cmd` = steps with a commanded stabiliser torque (only ever assigned in "
        "STABILISING, so 0 by construction); `delivered` = share of the integral of |torque "
        "through the motors' first-order lag (tau_m = VehicleParams.motor_lag_s)| that lands "
        "outside the STABILISING phase / outside the human window. The target uses delivered.",
        "",
        "f wy: the linearly detrended, Hann-windowed omega_y power spectrum in 0-3 Hz has a "
        "distinct peak when, smoothed over 9 bins, its maximum is >= 3x its median; f wy is "
        "then the largest raw bin's frequency, else `-` (medians skip those runs; "
        "`(distinct peaks)` counts the runs that had one). Swing-band share: omega_y power in "
        "0.5-0.9 Hz / all non-DC power.", "",
        "## Targets (ASSIST vs MANUAL)", "",
        "| target | measured | goal | status | note |", "|---|---|---|---|---|",
    ]
    for t in targets(runs):
        lines.append(f"| {_md(t.name)} | {_fmt(t.measured)} | {t.target} | {t.status} | "
                     f"{_md(t.note)} |")
    if "targets_assist_rate" in agg:
        lines += ["", "## Targets (ASSIST_RATE vs MANUAL; the variant, not the paper's version)",
                  "", "| target | measured | goal | status | note |", "|---|---|---|---|---|"]
        for t in agg["targets_assist_rate"]:
            lines.append(f"| {_md(t['name'])} | {_fmt(t['measured'])} | {t['target']} | "
                         f"{t['status']} | {_md(t['note'])} |")
    lines += ["", "## Per mode", "",
              "| mode | runs | passes | median RMS wz | max peak wz | median RMS wy | "
              "median f wy Hz (distinct peaks) | median wy swing-band share | "
              "median t pass s | median floor | windows | win end <0.05 | "
              "yaw-centred windows | of them end <0.05 | "
              "median armed time in human win | median auto outside human win | "
              "median auto outside own phase label | "
              "max stab cmd outside STAB | max / median stab delivered outside STAB | "
              "max / median stab delivered outside human win | dwz/100ms @0 | @mean surge | "
              "win end \\|wz - r_cmd\\| <0.05 |",
              "|" + "---|" * 23]
    for mode, s in agg["modes"].items():
        lines.append(
            f"| {mode} | {s['runs']} | {s['passes']} | {_fmt(s['median_rms_omega_z_rad_s'])} | "
            f"{_fmt(s['max_peak_omega_z_rad_s'])} | {_fmt(s['median_rms_omega_y_rad_s'])} | "
            f"{_fmt(s['median_dominant_omega_y_hz'], 2)} ({s['distinct_omega_y_peaks']}) | "
            f"{_fmt(s['median_omega_y_swing_band_share'])} | "
            f"{_fmt(s['median_time_to_pass_s'], 1)} | {_fmt(s['median_turning_floor_rad_s'])} | "
            f"{s['windows']} | {_fmt(s['windows_end_below_threshold_share'])} | "
            f"{s['straight_windows']} | "
            f"{_fmt(s['straight_windows_end_below_threshold_share'])} | "
            f"{_fmt(s['median_armed_time_in_human_window_share'])} | "
            f"{_fmt(s['median_automatic_action_outside_human_window_share'])} | "
            f"{_fmt(s['median_automatic_action_outside_phase_label_share'])} | "
            f"{_fmt(s['max_stabiliser_commanded_outside_stabilising_share'])} | "
            f"{_fmt(s['max_stabiliser_delivered_outside_stabilising_share'])} / "
            f"{_fmt(s['median_stabiliser_delivered_outside_stabilising_share'])} | "
            f"{_fmt(s['max_stabiliser_delivered_outside_human_window_share'])} / "
            f"{_fmt(s['median_stabiliser_delivered_outside_human_window_share'])} | "
            f"{_fmt(s['median_yaw_limit_zero_surge_rad_s'])} | "
            f"{_fmt(s['median_yaw_limit_mean_surge_rad_s'])} | "
            f"{_fmt(s['windows_end_near_command_share'])} |")
    lines += ["", "## Comparisons (median over participants and seeds)", "",
              "| comparison | pairs | RMS wz ratio | RMS wy ratio | f wy Hz (a / b) | "
              "wy swing-band share (a / b) | "
              "passes (a / b) | a passes every b ring | median time ratio | max time ratio |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for key, label in (("assist_vs_manual", "ASSIST / MANUAL"),
                       ("continuous_vs_manual", "CONTINUOUS / MANUAL"),
                       ("assist_vs_continuous", "ASSIST / CONTINUOUS"),
                       ("assist_rate_vs_manual", "ASSIST_RATE / MANUAL"),
                       ("assist_rate_vs_continuous", "ASSIST_RATE / CONTINUOUS"),
                       ("assist_rate_vs_assist", "ASSIST_RATE / ASSIST")):
        c = agg.get(key)
        if c is None:
            continue
        if not c["pairs"]:
            continue
        lines.append(
            f"| {label} | {c['pairs']} | {_fmt(c['median_rms_omega_z_ratio'])} | "
            f"{_fmt(c['median_rms_omega_y_ratio'])} | "
            f"{_fmt(c['median_dominant_omega_y_hz'], 2)} / "
            f"{_fmt(c['baseline_median_dominant_omega_y_hz'], 2)} | "
            f"{_fmt(c['median_omega_y_swing_band_share'])} / "
            f"{_fmt(c['baseline_median_omega_y_swing_band_share'])} | "
            f"{c['passes']} / {c['baseline_passes']} | {_fmt(c['passes_every_baseline_ring'])} | "
            f"{_fmt(c['median_time_ratio'], 2)} | {_fmt(c['max_time_ratio'], 2)} |")
    lines += ["", "## Per run", "",
              "| " + " | ".join(_md(h) for _, h in RUN_COLUMNS) + " |",
              "|" + "---|" * len(RUN_COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[k]) for k, _ in RUN_COLUMNS) + " |")
    (out / "metrics.md").write_text("\n".join(lines) + "\n")
    return agg


def plot_rates(out: Path, logs: list[FlightLog], seed: int = 0) -> list[Path]:
    """omega_z.png and omega_y.png like the paper's figures: a row per participant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = [lg for lg in logs if lg.seed == seed]
    participants = sorted({lg.participant for lg in chosen})
    paths: list[Path] = []
    if not participants:
        return paths
    for axis, symbol, fname in ((2, r"$\omega_z^b$", "omega_z.png"),
                                (1, r"$\omega_y^b$", "omega_y.png")):
        fig, axes = plt.subplots(len(participants), 1, figsize=(9, 2.6 * len(participants)),
                                 sharex=True, squeeze=False)
        for row, p in enumerate(participants):
            ax = axes[row][0]
            for mode, style, label in ((Mode.MANUAL, "-", "without assistance (MANUAL)"),
                                       (Mode.ASSIST, "-", "with assistance (ASSIST)"),
                                       (Mode.CONTINUOUS, "--", "always-on (CONTINUOUS)"),
                                       (Mode.ASSIST_RATE, "-.", "rate variant (ASSIST_RATE)")):
                for lg in chosen:
                    if lg.participant == p and lg.mode is mode:
                        ax.plot(lg.t, lg.rate[:, axis], style, color=COLOURS[mode.value],
                                lw=1.0 if mode is not Mode.CONTINUOUS else 0.8, label=label,
                                alpha=0.9)
                        if lg.passed_t_s is not None:
                            ax.axvline(lg.passed_t_s, color=COLOURS[mode.value], lw=0.6, ls=":")
            ax.axhline(0.0, color="k", lw=0.4)
            ax.set_ylabel(f"{symbol} (rad/s)")
            ax.set_title(f"Participant {p} ({participant_name(p)}), seed {seed}", fontsize=9)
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
        "automatic_action": (np.max(np.abs(log.throttle - log.manual_throttle), axis=1)
                             > 1e-6).astype(float),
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
