"""Aggregates over the crossing flights and the issue's targets, measured, never tuned to pass.

`comparison` (a variant against a baseline over matching flights), `mode_summary` (medians and
worst runs of one variant), `targets` (the issue's targets for the candidate, per pilot kind,
met / MISSED / n/a) and `aggregate` (all of it for a results file). Pure.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from statistics import median
from typing import Any

from lab.experiment.hand_measures import LIGHT_YAW_NORM
from lab.experiment.metrics import (
    FAST_TURN_RAD_S,
    PERCEPTION_THRESHOLD_RAD_S,
    RELEASE_SETTLE_S,
    STOP_ALLOWANCE_S,
    RunMetrics,
)


@dataclass
class Target:
    name: str
    measured: float | None
    target: str
    ok: bool | None
    note: str = ""
    kind: str = ""

    @property
    def status(self) -> str:
        return "n/a" if self.ok is None else ("met" if self.ok else "MISSED")


def _select(runs: list[RunMetrics], kind: str | None) -> list[RunMetrics]:
    return [r for r in runs if kind is None or r.pilot_kind == kind]


def _pairs(runs: list[RunMetrics], a: str, b: str,
           kind: str | None = None) -> list[tuple[RunMetrics, RunMetrics]]:
    idx = {(r.pilot_kind, r.participant, r.seed, r.mode): r for r in runs}
    return [(r, idx[(r.pilot_kind, r.participant, r.seed, b)]) for r in _select(runs, kind)
            if r.mode == a and (r.pilot_kind, r.participant, r.seed, b) in idx]


def _median(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(median(values)) if values else None


def _max(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return max(values) if values else None


def _ratio(x: float | None, y: float | None) -> float | None:
    return x / y if x is not None and y is not None and y > 1e-12 else None  # no 0/0 noise


RATIO_FIELDS = ("rms_omega_z_rad_s", "osc_rms_omega_z_rad_s", "rms_omega_y_rad_s",
                "whole_rms_omega_z_rad_s", "whole_osc_rms_omega_z_rad_s", "whole_rms_omega_y_rad_s")


def comparison(runs: list[RunMetrics], a: str, b: str, kind: str | None = None) -> dict[str, Any]:
    """Variant a against baseline b over matching (pilot kind, participant, seed) pairs."""
    pairs = _pairs(runs, a, b, kind)
    both = [(x, y) for x, y in pairs if x.passed and y.passed]
    b_passed = [(x, y) for x, y in pairs if y.passed]
    out: dict[str, Any] = {"pairs": len(pairs)}
    for f in RATIO_FIELDS:
        out[f"median_{f}_ratio"] = _median([_ratio(getattr(x, f), getattr(y, f))
                                            for x, y in pairs])
    times = [x.time_to_pass_s / y.time_to_pass_s for x, y in both]
    out.update({
        "passes": sum(x.passed for x, _ in pairs),
        "baseline_passes": sum(y.passed for _, y in pairs),
        "passes_every_baseline_ring": all(x.passed for x, _ in b_passed),
        "median_time_ratio": _median(times),
        "max_time_ratio": max(times, default=None),
        "faster_pairs": sum(t < 1.0 for t in times),
        "timed_pairs": len(times),
        "omega_y_better_pairs": sum(x.rms_omega_y_rad_s < y.rms_omega_y_rad_s for x, y in pairs),
        "omega_z_better_pairs": sum(x.rms_omega_z_rad_s < y.rms_omega_z_rad_s for x, y in pairs),
    })
    return out


def _pooled(rs: list[RunMetrics], share: str, count: str) -> float | None:
    n = sum(getattr(r, count) for r in rs if getattr(r, share) is not None)
    k = sum(round(getattr(r, share) * getattr(r, count)) for r in rs
            if getattr(r, share) is not None)
    return k / n if n else None


def mode_summary(runs: list[RunMetrics], mode: str, kind: str | None = None) -> dict[str, Any]:
    rs = [r for r in _select(runs, kind) if r.mode == mode]
    med = {f: _median([getattr(r, f) for r in rs]) for f in (
        "rms_omega_z_rad_s", "osc_rms_omega_z_rad_s", "peak_omega_z_rad_s", "rms_omega_y_rad_s",
        "dominant_omega_y_hz", "omega_y_swing_band_share", "turning_floor_rad_s",
        "mean_abs_yaw_stick_norm", "whole_rms_omega_z_rad_s", "whole_osc_rms_omega_z_rad_s",
        "whole_rms_omega_y_rad_s", "release_pitch_swing_deg", "release_max_omega_z_rad_s",
        "armed_time_idle_share", "stabiliser_delivered_outside_stabilising_share",
        "stabiliser_delivered_outside_pilot_window_share", "armed_time_in_pilot_window_share",
        "armed_time_in_stick_window_share", "auto_outside_pilot_window_share",
        "auto_outside_pilot_window_steps_share", "auto_outside_stick_window_share",
        "auto_outside_stick_window_steps_share",
        "differs_from_manual_outside_stick_window_steps_share",
        "self_reported_auto_outside_pilot_window_share", "yaw_limit_zero_surge_rad_s",
        "yaw_limit_mean_surge_rad_s", "opposing_torque_share", "opposing_torque_light_share",
        "idle_while_steady_share", "idle_while_steady_own_map_share")}
    duration = sum(r.flight_time_s for r in rs)
    return {
        "runs": len(rs),
        "passes": sum(r.passed for r in rs),
        "median_time_to_pass_s": _median([r.time_to_pass_s for r in rs if r.passed]),
        **{f"median_{k}": v for k, v in med.items()},
        "max_peak_omega_z_rad_s": _max([r.peak_omega_z_rad_s for r in rs]),
        "max_peak_omega_z_slow_stick_rad_s": _max([r.peak_omega_z_slow_stick_rad_s for r in rs]),
        "max_peak_omega_z_settled_slow_stick_rad_s": _max(
            [r.peak_omega_z_settled_slow_stick_rad_s for r in rs]),
        "max_release_pitch_swing_deg": _max([r.release_pitch_swing_deg for r in rs]),
        "max_release_max_omega_z_rad_s": _max([r.release_max_omega_z_rad_s for r in rs]),
        "releases": sum(r.release_pitch_swing_deg is not None for r in rs),
        "distinct_omega_y_peaks": sum(math.isfinite(r.dominant_omega_y_hz) for r in rs),
        "windows": sum(r.windows for r in rs),
        "windows_per_s": sum(r.windows for r in rs) / duration if duration > 0 else None,
        "windows_with_stabilising_share": _pooled(rs, "windows_with_stabilising_share",
                                                  "windows"),
        "windows_end_below_threshold_share": _pooled(rs, "windows_end_below_threshold_share",
                                                     "windows"),
        "windows_end_near_command_share": _pooled(rs, "windows_end_near_command_share",
                                                  "windows"),
        "pilot_events_per_s": sum(r.pilot_events for r in rs) / duration if duration else None,
        "stick_events_per_s": sum(r.stick_events for r in rs) / duration if duration else None,
        "max_stabiliser_delivered_outside_stabilising_share": _max(
            [r.stabiliser_delivered_outside_stabilising_share for r in rs]),
        "max_opposing_torque_share": _max([r.opposing_torque_share for r in rs]),
        "min_idle_while_steady_share": _min([r.idle_while_steady_share for r in rs]),
        "participants": participant_summary(rs),
    }


PARTICIPANT_FIELDS = ("time_to_pass_s", "rms_omega_y_rad_s", "release_pitch_swing_deg",
                      "opposing_torque_share", "opposing_torque_light_share",
                      "idle_while_steady_share")


def _min(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return min(values) if values else None


def participant_summary(rs: list[RunMetrics]) -> dict[str, dict[str, Any]]:
    """Per participant (of one variant and pilot kind): rings passed and the medians over its
    flights (time over the passed ones)."""
    out: dict[str, dict[str, Any]] = {}
    for p in sorted({r.participant for r in rs}):
        mine = [r for r in rs if r.participant == p]
        row: dict[str, Any] = {"runs": len(mine), "passes": sum(r.passed for r in mine)}
        for f in PARTICIPANT_FIELDS:
            row[f"median_{f}"] = _median([getattr(r, f) for r in mine
                                          if f != "time_to_pass_s" or r.passed])
        out[str(p)] = row
    return out


def _worst(s: dict[str, Any], field: str, high_is_bad: bool = True) -> float | None:
    """The worst participant's median of `field` in a mode summary."""
    values = [row[f"median_{field}"] for row in s["participants"].values()]
    return (_max if high_is_bad else _min)(values)


def hand_goals(runs: list[RunMetrics], kind: str, candidate: str) -> list[Target]:
    """The goals of the pilot-first issue (numbered as there), for `candidate` under `kind`:
    MANUAL's task performance, CONTINUOUS's damping, the hand's two measures."""
    out: list[Target] = []
    name = candidate.upper()
    modes = {r.mode for r in _select(runs, kind)}
    s = mode_summary(runs, candidate, kind)

    def add(label: str, value: float | None, goal: str, ok: bool | None, note: str = "") -> None:
        out.append(Target(label, value, goal, ok, note, kind))

    if "manual" in modes and candidate != "manual":
        m = mode_summary(runs, "manual", kind)
        add(f"1. {name}: rings passed minus MANUAL's", float(s["passes"] - m["passes"]), ">= 0",
            s["passes"] >= m["passes"], f"{s['passes']}/{s['runs']} vs {m['passes']}/{m['runs']}")
        r = _ratio(s["median_time_to_pass_s"], m["median_time_to_pass_s"])
        vm = comparison(runs, candidate, "manual", kind)
        worst = [(_ratio(row["median_time_to_pass_s"],
                         m["participants"].get(p, {}).get("median_time_to_pass_s")))
                 for p, row in s["participants"].items()]
        add(f"1. {name} / MANUAL: median time to pass", r, "<= 1.0", _le(r, 1.0),
            f"paired median {_fmt3(vm['median_time_ratio'])} over {vm['timed_pairs']} pairs; "
            f"worst participant {_fmt3(_max(worst))}")
    if "continuous" in modes and candidate != "continuous":
        c = mode_summary(runs, "continuous", kind)
        r = _ratio(s["median_rms_omega_y_rad_s"], c["median_rms_omega_y_rad_s"])
        add(f"2. {name} / CONTINUOUS: RMS omega_y (medians)", r, "<= 1.05", _le(r, 1.05),
            f"{_fmt3(s['median_rms_omega_y_rad_s'])} vs {_fmt3(c['median_rms_omega_y_rad_s'])}")
        r = _ratio(s["median_release_pitch_swing_deg"], c["median_release_pitch_swing_deg"])
        add(f"2. {name} / CONTINUOUS: swing {RELEASE_SETTLE_S:g} s after release (medians)", r,
            "<= 1.0", _le(r, 1.0), f"{_fmt3(s['median_release_pitch_swing_deg'])} vs "
            f"{_fmt3(c['median_release_pitch_swing_deg'])} deg; worst participant "
            f"{_fmt3(_worst(s, 'release_pitch_swing_deg'))} deg")
    o = s["median_opposing_torque_share"]
    add(f"3. {name}: yaw torque against a deflected yaw stick (median)", o, "<= 0.10",
        _le(o, 0.10), f"worst participant {_pct(_worst(s, 'opposing_torque_share'), 1)}; "
        f"worst flight {_pct(s['max_opposing_torque_share'], 1)}; over every |yaw| > "
        f"{LIGHT_YAW_NORM:g} {_pct(s['median_opposing_torque_light_share'], 1)} (worst "
        f"participant {_pct(_worst(s, 'opposing_torque_light_share'), 1)})")
    i = s["median_idle_while_steady_share"]
    add(f"4. {name}: no action beyond MANUAL's mixing while steady and calm (median)", i,
        ">= 0.50", None if i is None else i >= 0.5,
        f"worst participant {_pct(_worst(s, 'idle_while_steady_share', high_is_bad=False), 1)}; "
        f"against its own stick map {_pct(s['median_idle_while_steady_own_map_share'], 1)}")
    return out


def _pct(x: float | None, digits: int = 0) -> str:
    return "-" if x is None else f"{100 * x:.{digits}f} %"


def _le(x: float | None, bound: float) -> bool | None:
    return None if x is None else x <= bound + 1e-12


def targets(runs: list[RunMetrics], kind: str, candidate: str, paper: str = "assist",
            turns: dict[str, Any] | None = None) -> list[Target]:
    """The issue's targets for `candidate` under pilot `kind`, measured; never tuned to pass.

    `turns`: the turn-authority summary (manoeuvres.turn_summary) for the full-stick rates."""
    out: list[Target] = []
    name = candidate.upper()
    modes = {r.mode for r in _select(runs, kind)}

    def add(label: str, value: float | None, goal: str, ok: bool | None, note: str = "") -> None:
        out.append(Target(label, value, goal, ok, note, kind))

    s = mode_summary(runs, candidate, kind)
    if paper in modes and paper != candidate:
        vp = comparison(runs, candidate, paper, kind)
        for label, key, better, of in (
                ("ring time", "median_time_ratio", "faster_pairs", "timed_pairs"),
                ("RMS omega_y", "median_rms_omega_y_rad_s_ratio", "omega_y_better_pairs", "pairs"),
                ("RMS omega_z", "median_rms_omega_z_rad_s_ratio", "omega_z_better_pairs", "pairs")):
            r = vp[key]
            add(f"{name} / {paper.upper()}: {label} (median ratio)", r, "< 1",
                None if r is None else r < 1.0, f"better in {vp[better]} of {vp[of]} pairs")
        a = s["median_auto_outside_pilot_window_share"]
        b = mode_summary(runs, paper, kind)["median_auto_outside_pilot_window_share"]
        add(f"{name} vs {paper.upper()}: automatic action outside the pilot windows (median)",
            a, f"< {paper.upper()}'s", None if a is None or b is None else a < b,
            f"{paper.upper()}: {_pct(b, 1)}")
        if turns is not None:
            ra = _full_stick_rate(turns, candidate, kind)
            rb = _full_stick_rate(turns, paper, kind)
            add(f"{name} vs {paper.upper()}: steady turn rate at full yaw stick, rad/s", ra,
                f"> {paper.upper()}'s", None if ra is None or rb is None else ra > rb,
                f"{paper.upper()}: {_fmt3(rb)}")
    if "continuous" in modes and candidate != "continuous":
        vc = comparison(runs, candidate, "continuous", kind)
        r = vc["median_time_ratio"]
        add(f"{name} / CONTINUOUS: ring time (median ratio)", r, "<= 1.0", _le(r, 1.0),
            f"faster in {vc['faster_pairs']} of {vc['timed_pairs']} pairs; "
            f"max {_fmt3(vc['max_time_ratio'])}")
        for label, key in (("RMS omega_y", "median_rms_omega_y_rad_s_ratio"),
                           ("RMS omega_z", "median_rms_omega_z_rad_s_ratio")):
            r = vc[key]
            add(f"{name} / CONTINUOUS: {label} (median ratio)", r, "<= 1.0", _le(r, 1.0))
        add(f"{name}: share of rings passed", s["passes"] / s["runs"] if s["runs"] else None,
            "1.0 (every ring)", s["passes"] == s["runs"] if s["runs"] else None,
            f"{s['passes']} of {s['runs']}; CONTINUOUS {vc['baseline_passes']} of {vc['pairs']}")
    if "manual" in modes and candidate != "manual":
        vm = comparison(runs, candidate, "manual", kind)
        r = vm["median_rms_omega_z_rad_s_ratio"]
        add(f"{name} / MANUAL: RMS omega_z (median ratio)", r, "<= 0.35", _le(r, 0.35))
        r = vm["median_osc_rms_omega_z_rad_s_ratio"]
        add(f"{name} / MANUAL: RMS of the oscillating part of omega_z (median ratio)", r,
            "<= 0.35", _le(r, 0.35))
        r = vm["median_rms_omega_y_rad_s_ratio"]
        red = None if r is None else 1.0 - r
        add(f"{name} vs MANUAL: RMS omega_y reduction (median)", red, ">= 0.50",
            None if red is None else red >= 0.5)
    p = s["max_peak_omega_z_slow_stick_rad_s"]
    add(f"{name}: peak |omega_z| where the stick asks < {FAST_TURN_RAD_S} rad/s (worst run)", p,
        f"<= {FAST_TURN_RAD_S}", _le(p, FAST_TURN_RAD_S),
        f"median run {_fmt3(s['median_peak_omega_z_rad_s'])} (all samples); worst run where the "
        f"stick asked < {FAST_TURN_RAD_S} for >= {STOP_ALLOWANCE_S:g} s: "
        f"{_fmt3(s['max_peak_omega_z_settled_slow_stick_rad_s'])}")
    sw = s["max_release_pitch_swing_deg"]
    add(f"{name}: pitch swing {RELEASE_SETTLE_S:g} s after release, deg (worst run)", sw,
        "<= 0.2", _le(sw, 0.2), f"median {_fmt3(s['median_release_pitch_swing_deg'])}; "
        f"{s['releases']} releases")
    wz = s["max_release_max_omega_z_rad_s"]
    add(f"{name}: |omega_z| {RELEASE_SETTLE_S:g} s after release, rad/s (worst run)", wz,
        "<= 0.02", _le(wz, 0.02), f"median {_fmt3(s['median_release_max_omega_z_rad_s'])}")
    w = s["windows_with_stabilising_share"]
    add(f"{name}: windows whose stabilising phase runs (pooled)", w, ">= 0.90",
        None if w is None else w >= 0.9, f"{s['windows']} windows")
    w = s["windows_end_near_command_share"]
    add(f"{name}: windows ending within {PERCEPTION_THRESHOLD_RAD_S} rad/s of the commanded rate",
        w, ">= 0.90", None if w is None else w >= 0.9)
    if turns is not None:
        r = _full_stick_rate(turns, candidate, kind)
        add(f"{name}: steady turn rate at full yaw stick (surge 0.4), rad/s", r, ">= 0.25",
            None if r is None else r >= 0.25)
    a = s["median_auto_outside_pilot_window_share"]
    add(f"{name}: automatic action outside the pilot windows (median, by amount)", a,
        "<= 0.05 (moonshot)", _le(a, 0.05),
        f"by steps {_pct(s['median_auto_outside_pilot_window_steps_share'], 1)}; "
        f"the sticks' windows: {_pct(s['median_auto_outside_stick_window_share'], 1)}")
    return out


def _fmt3(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _full_stick_rate(turns: dict[str, Any], label: str, kind: str) -> float | None:
    """Median steady rate at full yaw stick for `label` (kind's stick, else the ideal one)."""
    by = turns.get(label, {})
    row = by.get("discrete" if kind == "discrete" else "analog")  # the scripted stick kinds
    if not row:
        return None
    return row.get("1.0", {}).get("median_steady_rate_rad_s")


def aggregate(runs: list[RunMetrics], candidate: str | None = None, paper: str = "assist",
              turns: dict[str, Any] | None = None) -> dict[str, Any]:
    from lab.experiment.variants import pick_candidate

    candidate = pick_candidate(list(dict.fromkeys(r.mode for r in runs)), candidate)
    from lab.pilots.kinds import PILOT_KINDS

    kinds = sorted({r.pilot_kind for r in runs}, key=PILOT_KINDS.index)
    modes = list(dict.fromkeys(r.mode for r in runs))
    out: dict[str, Any] = {"candidate": candidate, "paper": paper, "kinds": {}}
    for kind in kinds:
        present = [m for m in modes if any(r.mode == m and r.pilot_kind == kind for r in runs)]
        comps = {f"{a}_vs_{b}": comparison(runs, a, b, kind)
                 for a in present for b in ("manual", "continuous", paper)
                 if a != b and b in present}
        out["kinds"][kind] = {
            "modes": {m: mode_summary(runs, m, kind) for m in present},
            "comparisons": comps,
            "goals": [{**asdict(t), "status": t.status}
                      for t in hand_goals(runs, kind, candidate)]
            if candidate is not None and candidate in present else [],
            "targets": [{**asdict(t), "status": t.status}
                        for t in targets(runs, kind, candidate, paper, turns)]
            if candidate is not None and candidate in present else [],
        }
    return out
