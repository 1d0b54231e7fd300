"""The trade-off: automatic action outside the human windows against damping and ring time.

For each law and its main parameters (SWEEP: variants registered in variants.py), the crossing
flights of one pilot kind (the analog hand by default), and per point the medians over
participants and seeds of: the share of the automatic action (by amount) outside the 200 ms
after the pilot's own intention events (metrics.py), RMS omega_y, RMS omega_z and the ring time.
The moonshot region is <= 5 % outside with RMS omega_y no worse than CONTINUOUS's; the frontier
is the set of points that no other point beats on both the outside share and RMS omega_y.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from statistics import median
from typing import Any

from lab.experiment.crossing import CrossingConfig
from lab.experiment.metrics import RunMetrics
from lab.experiment.variants import register
from schemas.common import Mode

MOONSHOT_OUTSIDE = 0.05


@dataclass(frozen=True)
class SweepPoint:
    label: str
    law: str
    setting: str


def _point(label: str, mode: Mode, law: str, setting: str, params: dict[str, Any],
           rate_param: str | None = None) -> SweepPoint:
    register(label, mode, f"{law}: {setting}", params, rate_param)
    return SweepPoint(label, law, setting)


def default_sweep() -> list[SweepPoint]:
    """The laws and their main parameters (registered as variants on the first call)."""
    pts = [SweepPoint("manual", "MANUAL", "-"),
           SweepPoint("assist", "ASSIST", "hand_back=repeat (default)"),
           SweepPoint("assist-literal", "ASSIST", "hand_back=literal"),
           _point("assist-nopid-stab", Mode.ASSIST, "ASSIST", "pid_in_stabilising_phase=false",
                  {"window.pid_in_stabilising_phase": False}),
           SweepPoint("assist_rate", "ASSIST_RATE", "defaults"),
           SweepPoint("assist_turn", "ASSIST_TURN", "defaults")]
    turn_rate = "turn.max_yaw_rate_rad_s"
    for tail, fade in ((0.0, 0.0), (0.75, 0.5), (3.0, 2.0)):
        pts.append(_point(f"assist_turn-tail{tail:g}", Mode.ASSIST_TURN, "ASSIST_TURN",
                          f"release_tail_s={tail:g}, tail_fade_s={fade:g}",
                          {"turn.release_tail_s": tail, "turn.tail_fade_s": fade}, turn_rate))
    pts.append(_point("assist_turn-literal", Mode.ASSIST_TURN, "ASSIST_TURN", "hand_back=literal",
                      {"window.hand_back": "literal"}, turn_rate))
    pts.append(_point("assist_turn-preempt", Mode.ASSIST_TURN, "ASSIST_TURN",
                      "protect_window=false (events preempt after window.protected_s)",
                      {"turn.protect_window": False}, turn_rate))
    pts.append(_point("assist_turn-rate0.5", Mode.ASSIST_TURN, "ASSIST_TURN",
                      "max_yaw_rate_rad_s=0.5 (ArduPilot Blimp's anchor)",
                      {"turn.max_yaw_rate_rad_s": 0.5}, turn_rate))
    pts.append(_point("assist_turn-window0.4", Mode.ASSIST_TURN, "ASSIST_TURN",
                      "window_s=0.4 (0.2 + 0.2)", {"window.window_s": 0.4,
                                                   "window.balancing_s": 0.2,
                                                   "window.stabilising_s": 0.2}, turn_rate))
    pts.append(SweepPoint("continuous", "CONTINUOUS", "defaults"))
    half = {"continuous.kp_n_per_rad": 0.3, "continuous.ki_n_per_rad_s": 0.15,
            "continuous.kd_n_s_per_rad": 0.225, "continuous.yaw_rate_kp_n_m_s_per_rad": 0.01,
            "continuous.yaw_rate_ki_n_m_per_rad": 0.005}
    pts.append(_point("continuous-half", Mode.CONTINUOUS, "CONTINUOUS", "all gains x 0.5", half,
                      "continuous.max_yaw_rate_rad_s"))
    return pts


def _med(values: list[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(median(v)) if v else None


def summarise(points: list[SweepPoint], runs: list[RunMetrics]) -> list[dict[str, Any]]:
    rows = []
    for p in points:
        rs = [r for r in runs if r.mode == p.label]
        if not rs:
            continue
        rows.append({
            "label": p.label, "law": p.law, "setting": p.setting, "runs": len(rs),
            "passes": sum(r.passed for r in rs),
            "auto_outside_pilot_window_share": _med([r.auto_outside_pilot_window_share
                                                     for r in rs]) or 0.0,
            "auto_outside_pilot_window_steps_share": _med(
                [r.auto_outside_pilot_window_steps_share for r in rs]),
            "self_reported_outside_share": _med(
                [getattr(r, "self_reported_auto_outside_pilot_window_share", None) for r in rs]),
            "rms_omega_y_rad_s": _med([r.rms_omega_y_rad_s for r in rs]),
            "whole_rms_omega_y_rad_s": _med([r.whole_rms_omega_y_rad_s for r in rs]),
            "rms_omega_z_rad_s": _med([r.rms_omega_z_rad_s for r in rs]),
            "time_to_pass_s": _med([r.time_to_pass_s for r in rs if r.passed]),
            "release_pitch_swing_deg": _med([r.release_pitch_swing_deg for r in rs]),
        })
    for row in rows:
        row["frontier"] = not any(
            o is not row and o["auto_outside_pilot_window_share"]
            <= row["auto_outside_pilot_window_share"]
            and o["rms_omega_y_rad_s"] <= row["rms_omega_y_rad_s"]
            and (o["auto_outside_pilot_window_share"] < row["auto_outside_pilot_window_share"]
                 or o["rms_omega_y_rad_s"] < row["rms_omega_y_rad_s"]) for o in rows)
    return rows


def moonshot(rows: list[dict[str, Any]], reference: str = "continuous") -> dict[str, Any]:
    """Whether any point is in the moonshot region, and the best damping inside the 5 %."""
    ref = next((r for r in rows if r["label"] == reference), None)
    inside = [r for r in rows if r["auto_outside_pilot_window_share"] <= MOONSHOT_OUTSIDE
              and r["label"] != "manual"]
    best = min(inside, key=lambda r: r["rms_omega_y_rad_s"], default=None)
    ref_wy = None if ref is None else ref["rms_omega_y_rad_s"]
    return {
        "reference": reference, "reference_rms_omega_y_rad_s": ref_wy,
        "best_within_5pct": None if best is None else best["label"],
        "best_within_5pct_rms_omega_y_rad_s": None if best is None else best[
            "rms_omega_y_rad_s"],
        "reached": bool(best is not None and ref_wy is not None
                        and best["rms_omega_y_rad_s"] <= ref_wy),
    }


def write(out: Path, config: CrossingConfig, points: list[SweepPoint], runs: list[RunMetrics],
          command: str, wall_s: float, load: str, reused: int = 0) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    rows = summarise(points, runs)
    shot = moonshot(rows)
    with (out / "tradeoff.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "tradeoff.json").write_text(json.dumps({
        "command": command, "wall_time_s": wall_s, "load": load, "reused_flights": reused,
        "config": config.model_dump(mode="json"), "points": rows, "moonshot": shot,
        "runs": [r.as_dict() for r in runs]}, indent=2, default=str) + "\n")
    lines = [
        "# Trade-off: automatic action outside the human windows vs damping and ring time", "",
        f"Command: `{command}`  ",
        f"{len(runs)} crossing flights ({', '.join(config.pilot_kinds)} pilot; "
        f"{len(config.participants)} participants x {config.seeds} seeds per point); wall time "
        f"{wall_s:.0f} s ({load})"
        + (f"; {reused} of them reused from identical flights in the `--reuse` files"
           " (deterministic: the same flights)" if reused else "") + ".", "",
        "*outside* = share of the automatic action (by amount: |throttle - the at-rest twin's|, "
        "summed over motors) outside the 200 ms after each of the pilot's own intention events, "
        "whole flight, release included; the rules and limits are those of "
        "crossing/metrics.md. Medians over participants and seeds. *frontier*: no other point "
        "has both a lower-or-equal outside share and a lower-or-equal RMS omega_y.", "",
        "*law's own report*: the same share computed from the state-dependent demand the law "
        "reports about itself (not independent; a cross-check).", "",
        "| law | setting | outside (amount) | outside (steps) | law's own report | RMS wy | "
        "whole RMS wy | RMS wz | ring time s | passes | release swing deg | frontier |",
        "|" + "---|" * 12]
    for r in rows:
        lines.append(
            f"| {r['law']} | {r['setting']} | {_p(r['auto_outside_pilot_window_share'])} | "
            f"{_p(r['auto_outside_pilot_window_steps_share'])} | "
            f"{_p(r['self_reported_outside_share'])} | {_f(r['rms_omega_y_rad_s'])} | "
            f"{_f(r['whole_rms_omega_y_rad_s'])} | {_f(r['rms_omega_z_rad_s'])} | "
            f"{_f(r['time_to_pass_s'], 1)} | {r['passes']}/{r['runs']} | "
            f"{_f(r['release_pitch_swing_deg'])} | {'yes' if r['frontier'] else ''} |")
    verdict = ("reached" if shot["reached"] else "not reached")
    lines += ["", f"Moonshot (<= {MOONSHOT_OUTSIDE:.0%} outside and RMS omega_y <= "
              f"CONTINUOUS's {_f(shot['reference_rms_omega_y_rad_s'])}): **{verdict}**; best "
              f"within 5 %: {shot['best_within_5pct'] or 'none'} (RMS omega_y "
              f"{_f(shot['best_within_5pct_rms_omega_y_rad_s'])}).", "",
              "![trade-off](tradeoff.png)"]
    (out / "tradeoff.md").write_text("\n".join(lines) + "\n")
    plot(out / "tradeoff.png", rows)
    return {"points": rows, "moonshot": shot}


def _f(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _p(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def plot(path: Path, rows: list[dict[str, Any]]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lab.experiment.report import colour

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ref = next((r for r in rows if r["label"] == "continuous"), None)
    for ax, key, ylabel in ((axes[0], "rms_omega_y_rad_s", "RMS omega_y (rad/s)"),
                            (axes[1], "time_to_pass_s", "ring time (s)")):
        laws = list(dict.fromkeys(r["law"] for r in rows))
        for law in laws:
            pts = [r for r in rows if r["law"] == law and r[key] is not None]
            if not pts:
                continue
            c = colour(pts[0]["label"].split("-")[0])
            xs = [100 * r["auto_outside_pilot_window_share"] for r in pts]
            ax.plot(xs, [r[key] for r in pts], "o", color=c, label=law, ms=5)
            own = [(100 * r["self_reported_outside_share"], r[key]) for r in pts
                   if r["self_reported_outside_share"] is not None]
            if own:
                ax.plot(*zip(*own, strict=True), "o", mfc="none", color=c, ms=5, alpha=0.6)
            for r, x in zip(pts, xs, strict=True):
                ax.annotate(r["setting"] if r["setting"] not in ("-", "defaults") else "",
                            (x, r[key]), fontsize=6, xytext=(3, 3), textcoords="offset points")
        ax.axvline(100 * MOONSHOT_OUTSIDE, color="k", lw=0.6, ls=":")
        if ref is not None and ref[key] is not None:
            ax.axhline(ref[key], color=colour("continuous"), lw=0.6, ls="--")
        ax.set_xlabel("automatic action outside the pilot's windows (%, by amount)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if key == "rms_omega_y_rad_s":
            ax.set_yscale("log")
            ax.legend(fontsize=7)
    fig.suptitle("Moonshot: left of the dotted line, at or below CONTINUOUS's dashed line "
                 "(filled: independent measure; hollow: the law's own report)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

