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
from pathlib import Path
from typing import Any

import numpy as np

from lab.experiment.crossing import (
    HARD_RINGS,
    PHASE_NAMES,
    CrossingConfig,
    FlightLog,
    participant_name,
)
from lab.experiment.metrics import RunMetrics
from lab.experiment.rules import RULES
from lab.experiment.tables import (  # noqa: F401  (_json_safe: the cache writes with it)
    MODE_COLUMNS,
    _cell,
    _fmt,
    _json_safe,
    sweep_rows,
    target_rows,
    turn_rows,
    write_summary,
)
from lab.experiment.targets import aggregate
from lab.experiment.variants import VARIANTS
from schemas.common import Mode

COLOURS = {"manual": "tab:red", "assist": "tab:blue", "continuous": "tab:green",
           "assist_rate": "tab:purple"}
EXTRA_COLOURS = ("tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def colour(label: str) -> str:
    if label in COLOURS:
        return COLOURS[label]
    return EXTRA_COLOURS[sorted(VARIANTS).index(label) % len(EXTRA_COLOURS)]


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
        (f"Rings: the hard set (flight seed s flies ring s % 6 of (distance m, bearing deg) "
         f"{list(HARD_RINGS)}), radius {config.ring_radius_m} m; " if config.ring_set == "hard"
         else f"Ring: centre {tuple(config.ring_centre_ned_m)} m NED, radius "
         f"{config.ring_radius_m} m; ") +
        f"start {tuple(config.start_ned_m)}, yaw {config.start_yaw_rad}; max flight "
        f"{config.max_flight_s:.0f} s, stop {config.stop_after_pass_s:g} s after the pass.  ",
        "Pilots: lab/pilots/kinds.py (`discrete`, `analog`, `analog-no-persistence`), the "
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
