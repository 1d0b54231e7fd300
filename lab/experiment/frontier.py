"""The frontier of the default's goals: what each setting of ASSIST_TURN buys on the two pairs
of goals that pull against each other, from crossing flights, with the physical limits that bind.

    python -m lab.experiment.frontier --out docs/results/frontier RESULTS/metrics.json [...]

Reads the flights of `blimp experiment crossing` results (metrics.json; several files pool, a
flight flown twice counts once), of one pilot kind (analog by default), and per variant takes
the medians over participants and seeds of the hand's measures (hand_measures.py: from the motor
commands, not the law's labels) and of the flight measures. Two panels:
- yaw torque against a clearly deflected stick (goal 3) against RMS omega_y over CONTINUOUS's
  (goal 2; each point also names its rings and its time over MANUAL's, goal 1): braking an
  overshoot while the stick is held is what pushes against the hand, and what damps;
- the share of the steady-and-calm time with no action (goal 4) against the swing 3 s after the
  release over CONTINUOUS's (goal 2): the longer and stronger the release tail, the less swing
  and the less time handed back.
The physical limits are computed from the vehicle's parameters (VehicleParams, the mixer) and
printed on the figure and in frontier.md.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from statistics import median
from typing import Any

from services.common.vehicle import VehicleParams
from services.controller.laws.assist_turn import yaw_drag_n_m_s
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams
from services.controller.shaping import swing_of

GOAL_OPPOSING = 0.10
GOAL_TIME_RATIO = 1.0
GOAL_OMEGA_Y_RATIO = 1.05
GOAL_SWING_RATIO = 1.0
GOAL_IDLE = 0.50


def _med(values: list[Any]) -> float | None:
    v = [float(x) for x in values if x is not None]
    return float(median(v)) if v else None


def load_runs(paths: list[Path], pilot_kind: str) -> list[dict[str, Any]]:
    """Every flight of `pilot_kind` in the results files, each (variant, participant, seed)
    once (the first file that has it)."""
    seen: set[tuple[str, int, int]] = set()
    runs = []
    for path in paths:
        for r in json.loads(path.read_text())["runs"]:
            key = (r["mode"], int(r["participant"]), int(r["seed"]))
            if r["pilot_kind"] != pilot_kind or key in seen:
                continue
            seen.add(key)
            runs.append(r)
    return runs


def summarise(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for label in dict.fromkeys(r["mode"] for r in runs):
        rs = [r for r in runs if r["mode"] == label]
        rows.append({
            "label": label, "flights": len(rs), "passed": sum(bool(r["passed"]) for r in rs),
            "time_to_pass_s": _med([r["time_to_pass_s"] for r in rs if r["passed"]]),
            "rms_omega_y_rad_s": _med([r["rms_omega_y_rad_s"] for r in rs]),
            "release_pitch_swing_deg": _med([r["release_pitch_swing_deg"] for r in rs]),
            "opposing_torque_share": _med([r["opposing_torque_share"] for r in rs]),
            "idle_while_steady_share": _med([r["idle_while_steady_share"] for r in rs]),
        })
    by = {r["label"]: r for r in rows}
    manual, cont = by.get("manual"), by.get("continuous")
    for row in rows:
        row["time_ratio_manual"] = _ratio(row["time_to_pass_s"], manual, "time_to_pass_s")
        row["swing_ratio_continuous"] = _ratio(row["release_pitch_swing_deg"], cont,
                                               "release_pitch_swing_deg")
        row["omega_y_ratio_continuous"] = _ratio(row["rms_omega_y_rad_s"], cont,
                                                 "rms_omega_y_rad_s")
    return rows


def _ratio(x: float | None, ref: dict[str, Any] | None, key: str) -> float | None:
    if x is None or ref is None or not ref[key]:
        return None
    return x / ref[key]


def physical_limits(vehicle: VehicleParams | None = None,
                    params: ControllerParams | None = None) -> dict[str, float]:
    """The numbers that bind: how fast the yaw drag alone slows an overshoot against the reverse
    couple, and how long a swing or a coast lasts once nothing acts."""
    v = vehicle or VehicleParams()
    p = params or ControllerParams()
    mixer = Mixer(v)
    iz = v.inertia_cg_kg_m2[2]
    drag = yaw_drag_n_m_s(v)
    rate = p.turn.max_yaw_rate_rad_s
    period_s, zeta = swing_of(v)
    omega_n = 2.0 * math.pi / period_s
    overshoot = 0.1
    tau_z = iz / drag
    return {
        "yaw_drag_time_constant_s": tau_z,
        "yaw_drag_decel_at_full_stick_rad_s2": drag * rate / iz,
        "full_stick_rate_rad_s": rate,
        "reverse_couple_decel_rad_s2": mixer.mz_max_n_m / iz,
        "overshoot_rad_s": overshoot,
        "drag_stop_overshoot_s": tau_z * math.log(rate / (rate - overshoot)),
        "couple_stop_overshoot_s": overshoot * iz / mixer.mz_max_n_m + v.motor_lag_s,
        "motor_lag_s": v.motor_lag_s,
        "swing_period_s": period_s,
        "swing_damping_ratio": zeta,
        "swing_decay_time_constant_s": 1.0 / (zeta * omega_n),
        "coast_time_constant_s": (v.mass_kg + v.added_mass_kg[0]) / v.linear_drag_n_s_m[0],
    }


def limits_text(lim: dict[str, float]) -> list[str]:
    return [
        f"Yaw: the drag alone (D_z = Dwz + Dvx r3^2, time constant Iz/D_z = "
        f"{lim['yaw_drag_time_constant_s']:.2f} s) slows a {lim['full_stick_rate_rad_s']:.1f} "
        f"rad/s turn at {lim['yaw_drag_decel_at_full_stick_rad_s2']:.3f} rad/s^2; the reverse "
        f"couple at {lim['reverse_couple_decel_rad_s2']:.2f} rad/s^2. A "
        f"{lim['overshoot_rad_s']:.1f} rad/s overshoot at full stick takes "
        f"{lim['drag_stop_overshoot_s']:.2f} s to coast off by drag, "
        f"{lim['couple_stop_overshoot_s']:.2f} s with the reverse couple (motor lag "
        f"{lim['motor_lag_s']:.2f} s included): never pushing against the stick leaves the "
        "braking to the pilot's own stick.",
        f"Swing: period {lim['swing_period_s']:.3f} s, damping ratio "
        f"{lim['swing_damping_ratio']:.3f}, so a swing left when the tail ends decays with "
        f"{lim['swing_decay_time_constant_s']:.1f} s; the blimp coasts with "
        f"{lim['coast_time_constant_s']:.1f} s ((m + m_Ax) / Dv_x), its balance shifting as it "
        "slows: a tail that holds the pitch target releases a steady force at its end, one that "
        "only damps does not; every second of tail is a second not handed back (goal 4).",
    ]


def plot(path: Path, rows: list[dict[str, Any]], lim: dict[str, float], title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 5.4))
    panels = (
        (axes[0], "opposing_torque_share", "omega_y_ratio_continuous",
         "yaw torque against a deflected stick (% of samples)",
         "RMS omega_y / CONTINUOUS's (median)",
         GOAL_OPPOSING, GOAL_OMEGA_Y_RATIO, "goal 3: <= 10 %", "goal 2: <= 1.05"),
        (axes[1], "idle_while_steady_share", "swing_ratio_continuous",
         "no action while steady and calm (% of that time)",
         "swing 3 s after release / CONTINUOUS's (median)",
         GOAL_IDLE, GOAL_SWING_RATIO, "goal 4: >= 50 %", "goal 2: <= 1.0"),
    )
    for ax, xkey, ykey, xlabel, ylabel, xgoal, ygoal, xnote, ynote in panels:
        # Points that land on one spot (settings that do not move this pair) share one label.
        spots: dict[tuple[float, float], list[str]] = {}
        for r in rows:
            x, y = r[xkey], r[ykey]
            if x is None or y is None:
                continue
            if r["label"] == "manual" and xkey == "opposing_torque_share":
                # 0 % by construction and far above on omega_y: named, not plotted.
                ax.annotate(f"MANUAL: 0 %, {y:.1f}x (off the panel) {r['passed']}/"
                            f"{r['flights']}", (0.02, 0.6), xycoords="axes fraction",
                            fontsize=7, va="top")
                continue
            default = r["label"] == "assist_turn"
            ax.plot(100 * x, y, "*" if default else "o", ms=13 if default else 6,
                    color="tab:red" if default else "tab:blue", zorder=3 if default else 2)
            name = r["label"].removeprefix("assist_turn-") if r["label"] != "assist_turn" \
                else "assist_turn (default)"
            spots.setdefault((round(100 * x), round(y, 2)), []).append(
                f"{name} {r['passed']}/{r['flights']}")
        for k, ((x, y), names) in enumerate(sorted(spots.items())):
            ax.annotate("; ".join(names), (x, y), fontsize=7,
                        xytext=(5, 6 if k % 2 else -11), textcoords="offset points")
        if ykey == "swing_ratio_continuous":
            ax.set_yscale("log")  # MANUAL swings ~25x CONTINUOUS
        ax.axvline(100 * xgoal, color="k", lw=0.7, ls=":")
        ax.axhline(ygoal, color="k", lw=0.7, ls="--")
        ax.annotate(xnote, (100 * xgoal, 1.0), xycoords=("data", "axes fraction"),
                    fontsize=7, va="top", ha="left", xytext=(3, -3), textcoords="offset points")
        ax.annotate(ynote, (1.0, ygoal), xycoords=("axes fraction", "data"), fontsize=7,
                    va="bottom", ha="right", xytext=(-3, 2), textcoords="offset points")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=9)
    fig.text(0.01, 0.01, "\n".join(limits_text(lim)), fontsize=6.5, va="bottom", wrap=True)
    fig.tight_layout(rect=(0, 0.12, 1, 0.96))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _f(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _p(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def write(out: Path, sources: list[Path], pilot_kind: str, command: str) -> dict[str, Any]:
    runs = load_runs(sources, pilot_kind)
    if not runs:
        raise SystemExit(f"no {pilot_kind} flights in {', '.join(map(str, sources))}")
    rows = summarise(runs)
    lim = physical_limits()
    out.mkdir(parents=True, exist_ok=True)
    participants = sorted({int(r["participant"]) for r in runs})
    seeds = sorted({int(r["seed"]) for r in runs})
    title = (f"ASSIST_TURN settings on the hard rings, {pilot_kind} pilot, participants "
             f"{','.join(map(str, participants))} x seeds {seeds[0]}..{seeds[-1]} (medians; "
             "star: the default; after each name: rings passed)")
    plot(out / "frontier.png", rows, lim, title)
    (out / "frontier.json").write_text(json.dumps(
        {"command": command, "sources": [str(s) for s in sources], "pilot_kind": pilot_kind,
         "rows": rows, "limits": lim}, indent=2) + "\n")
    lines = [
        "# The frontier of the default's goals", "",
        f"Generated by `{command}` from {len(runs)} crossing flights ({pilot_kind} pilot, "
        f"participants {participants}, seeds {seeds[0]}..{seeds[-1]}; the flights' own "
        "commands are in the sources' metrics.md).", "",
        "Medians over participants and seeds; the hand's measures are read from the motor "
        "commands (lab/experiment/hand_measures.py). Ratios are to MANUAL's ring time and to "
        "CONTINUOUS's swing and RMS omega_y in the same flights.", "",
        "| variant | rings | time / MANUAL | RMS wy / CONT | swing 3 s after release deg "
        "| swing / CONT | torque against stick | idle while steady |",
        "|" + "---|" * 8]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['passed']}/{r['flights']} | {_f(r['time_ratio_manual'])} | "
            f"{_f(r['omega_y_ratio_continuous'])} | {_f(r['release_pitch_swing_deg'])} | "
            f"{_f(r['swing_ratio_continuous'])} | {_p(r['opposing_torque_share'])} | "
            f"{_p(r['idle_while_steady_share'])} |")
    lines += ["", "Physical limits (computed from the vehicle's parameters):", ""]
    lines += [f"- {t}" for t in limits_text(lim)]
    lines += ["", "![frontier](frontier.png)"]
    (out / "frontier.md").write_text("\n".join(lines) + "\n")
    return {"rows": rows, "limits": lim}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sources", nargs="+", type=Path, help="metrics.json of crossing results")
    ap.add_argument("--out", type=Path, default=Path("results/frontier"))
    ap.add_argument("--pilot", default="analog", help="pilot kind")
    a = ap.parse_args(argv)
    command = "python -m lab.experiment.frontier --out {} --pilot {} {}".format(
        a.out, a.pilot, " ".join(str(s) for s in a.sources))
    result = write(a.out, list(a.sources), a.pilot, command)
    for r in result["rows"]:
        print(f"{r['label']:24s} rings {r['passed']}/{r['flights']} time/MAN "
              f"{_f(r['time_ratio_manual'])} swing/CONT {_f(r['swing_ratio_continuous'])} "
              f"against {_p(r['opposing_torque_share'])} idle {_p(r['idle_while_steady_share'])}")
    print(f"wrote {a.out}/frontier.png, frontier.md, frontier.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
