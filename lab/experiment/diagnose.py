"""Why a target is missed: diagnostics of a crossing run, read from its flights (not its medians).

`python -m lab.experiment.diagnose --results DIR/metrics.json --cache CACHE [--variant V]`
prints, for the variant (default the candidate, ASSIST_TURN):
- *outside*: where its automatic action outside the pilot's windows falls (0.2-0.4 s after a
  pilot event: the window that a protected or repeating window schedule opens late; > 0.4 s with
  a stick held: the repeat windows; after the release: the tail), per pilot kind;
- *osc*: how much of the 'oscillating part' of omega_z is the oscillating part of the turn the
  stick asked for (the stick map's rate reference, rebuilt from the logged sticks with the law's
  documented time constant and acceleration limit: the controller's definition, so a
  cross-check, not a measure) and how much is left around it;
- *misses*: every flight of the variant that missed the ring, flown again (deterministic), with
  where it crossed the ring's plane;
- *energy*: against every other variant, the paired median of the integral of the square of
  omega_y, omega_z and its oscillating part over the piloted span (RMS alone favours the
  slower law, whose span is longer);
- *peaks*: per pilot kind, the worst peak |omega_z| where the stick asks < 0.25 rad/s, what the
  stick asked in the 1.5 s before, and the rebuilt reference at that sample.
The first, second and fourth need the flights' logs: the run keeps those of seed 0 in its cache.
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path

import numpy as np

from lab.experiment.crossing import CrossingConfig, run_flight_in_process
from lab.experiment.flightlog import FlightLog
from lab.experiment.metrics import FAST_TURN_RAD_S, oscillating_part, rms
from lab.experiment.window_measures import automatic_action_amount, windows_after
from services.controller.params import ControllerParams

CATEGORIES = ("0.2-0.4 s after a pilot event", "> 0.4 s after, a stick held (repeat windows)",
              "> 0.4 s after, sticks centred", "after the release (tail)")


def _logs(cache: Path, label: str) -> list[FlightLog]:
    out = []
    for p in sorted(cache.glob("*.log.pickle")):
        log = pickle.loads(p.read_bytes())
        if log.label == label:
            out.append(log)
    return sorted(out, key=lambda g: (g.pilot_kind, g.participant, g.seed))


def _span(log: FlightLog) -> slice:
    k0 = int(np.argmax(np.asarray(log.armed, dtype=bool)))
    k1 = int(np.searchsorted(log.t, log.passed_t_s)) if log.passed_t_s is not None else len(log)
    return slice(k0, k1)


def rate_reference(t: np.ndarray, yaw: np.ndarray, full_rate: float, tau_s: float,
                   accel_max: float) -> np.ndarray:
    """The ASSIST_TURN stick map's reference rate from the logged yaw stick (its own rule)."""
    out = np.zeros(len(t))
    r = 0.0
    for k in range(1, len(t)):
        dt = t[k] - t[k - 1]
        if dt > 0.0:
            want = (yaw[k] * full_rate - r) / max(tau_s, dt)
            r += max(-accel_max, min(accel_max, want)) * dt
        out[k] = r
    return out


def outside(logs: list[FlightLog]) -> None:
    print("automatic action outside the pilot windows, as shares of all of it (by amount):")
    by: dict[str, dict[str, float]] = {}
    for log in logs:
        t = log.t
        amount = automatic_action_amount(log.throttle, log.rest_throttle, log.armed)
        ev = np.sort(log.pilot_events_t_s)
        out = ~windows_after(t, ev)
        k = np.searchsorted(ev, t, side="right") - 1
        since = np.where(k >= 0, t - ev[np.maximum(k, 0)], np.inf)
        released = t >= (log.release_t_s if log.release_t_s is not None else np.inf)
        held = np.any(np.abs(log.sticks[:, [0, 1, 3]]) > 0.05, axis=1)
        masks = (~released & (since < 0.4), ~released & (since >= 0.4) & held,
                 ~released & (since >= 0.4) & ~held, released)
        d = by.setdefault(log.pilot_kind, dict.fromkeys(("all", *CATEGORIES), 0.0))
        d["all"] += float(amount.sum())
        for name, m in zip(CATEGORIES, masks, strict=True):
            d[name] += float(amount[out & m].sum())
    for kind, d in by.items():
        total = d.pop("all") or 1.0
        print(f"  {kind}: outside {sum(d.values()) / total:.3f} = "
              + " + ".join(f"{v / total:.3f} ({name})" for name, v in d.items()))


def osc(logs: list[FlightLog], params: ControllerParams) -> None:
    turn = params.turn
    print("RMS of the oscillating part of omega_z (piloted span), median over the flights:")
    by: dict[str, list[tuple[float, float, float]]] = {}
    for log in logs:
        rate_hz = 1.0 / float(np.median(np.diff(log.t)))
        ref = rate_reference(log.t, log.sticks[:, 3], turn.max_yaw_rate_rad_s,
                             turn.rate_time_constant_s, turn.yaw_accel_rad_s2)
        wz, s = log.rate[:, 2], _span(log)
        by.setdefault(log.pilot_kind, []).append((
            rms(oscillating_part(wz, rate_hz)[s]), rms(oscillating_part(ref, rate_hz)[s]),
            rms(oscillating_part(wz - ref, rate_hz)[s])))
    for kind, rows in by.items():
        a, b, c = (float(np.median([r[i] for r in rows])) for i in range(3))
        print(f"  {kind}: omega_z {a:.4f}; of the asked-for turn (reference) {b:.4f}; "
              f"of omega_z - reference {c:.4f} ({len(rows)} flights)")


def peaks(logs: list[FlightLog], params: ControllerParams) -> None:
    turn = params.turn
    print(f"worst peak |omega_z| where the stick asks < {FAST_TURN_RAD_S} rad/s, per pilot kind:")
    worst: dict[str, tuple] = {}
    for log in logs:
        t, yaw, wz, s = log.t, log.sticks[:, 3], log.rate[:, 2], _span(log)
        ref = rate_reference(t, yaw, turn.max_yaw_rate_rad_s, turn.rate_time_constant_s,
                             turn.yaw_accel_rad_s2)
        idx = np.arange(len(t))[s][np.abs(yaw[s] * turn.max_yaw_rate_rad_s) < FAST_TURN_RAD_S]
        if idx.size == 0:
            continue
        k = int(idx[np.argmax(np.abs(wz[idx]))])
        before = (t > t[k] - 1.5) & (t <= t[k])
        row = (abs(wz[k]), log.participant, log.seed, t[k] - t[s.start], yaw[k],
               float(np.max(np.abs(yaw[before]))) * turn.max_yaw_rate_rad_s, ref[k],
               float(np.max(np.abs(wz[s]))))
        if log.pilot_kind not in worst or row[0] > worst[log.pilot_kind][0]:
            worst[log.pilot_kind] = row
    for kind, (p, part, seed, tk, y, asked, r, mx) in worst.items():
        print(f"  {kind}: {p:.3f} rad/s (p{part} seed {seed}, {tk:.2f} s after arming), stick "
              f"{y:+.2f} now, asked up to {asked:.3f} rad/s in the 1.5 s before; reference "
              f"{r:+.3f}; the flight's max |omega_z| {mx:.3f}")


def misses(results: dict, label: str) -> None:
    config = CrossingConfig(**results["config"])
    missed = [r for r in results["runs"] if r["mode"] == label and not r["passed"]]
    print(f"{label}: {len(missed)} missed rings; where they crossed the ring's plane:")
    for r in missed:
        log = run_flight_in_process(config, r["participant"], label, r["seed"], r["pilot_kind"])
        c, n = np.array(log.ring.centre_ned_m), np.array(log.ring.normal_ned)
        d = (log.position - c) @ n
        cross = np.where(np.sign(d[1:]) != np.sign(d[:-1]))[0]
        parts = []
        for k in cross[:3]:
            off = log.position[k] - c - d[k] * n
            way = "through" if d[k + 1] > d[k] else "back"
            parts.append(f"{way} at {log.t[k]:.1f} s, {np.linalg.norm(off):.2f} m off centre, "
                         f"heading {np.degrees(log.yaw[k]):.0f} deg")
        print(f"  {r['pilot_kind']} p{r['participant']} seed {r['seed']}: "
              + ("; ".join(parts) if parts else "never reached the ring's plane")
              + f" (ring radius {log.ring.radius_m} m)")


def energy(results: dict, label: str) -> None:
    """RMS over a span divides by its length, so a slower law's same transients look smaller;
    the integral of the square over the span (RMS^2 x flight time) does not."""
    idx = {(r["pilot_kind"], r["participant"], r["seed"], r["mode"]): r for r in results["runs"]}
    print(f"{label} against each baseline, paired median of the integral of the square over the "
          "piloted span (RMS^2 x time), and of the RMS ratio:")
    kinds = sorted({k[0] for k in idx})
    for base in sorted({k[3] for k in idx} - {label}):
        for kind in kinds:
            rows = {f: [] for f in ("rms_omega_y_rad_s", "rms_omega_z_rad_s",
                                    "osc_rms_omega_z_rad_s")}
            for (k, p, s, m), r in idx.items():
                o = idx.get((k, p, s, base))
                if k != kind or m != label or o is None:
                    continue
                for f, vals in rows.items():
                    if r[f] and o[f]:
                        vals.append(((r[f] ** 2 * r["flight_time_s"])
                                     / (o[f] ** 2 * o["flight_time_s"]), r[f] / o[f]))
            cells = [f"{f.split('_rad')[0]} {np.median([v[0] for v in vals]):.3f} "
                     f"(RMS {np.median([v[1] for v in vals]):.3f})"
                     for f, vals in rows.items() if vals]
            print(f"  vs {base}, {kind}: " + "; ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, required=True, help="a crossing run's metrics.json")
    ap.add_argument("--cache", type=Path, required=True, help="that run's --cache folder")
    ap.add_argument("--variant", default=None, help="default: the run's candidate")
    ap.add_argument("--parts", default="outside,osc,peaks,energy,misses",
                    help="which diagnostics (osc and peaks rebuild ASSIST_TURN's reference)")
    args = ap.parse_args()
    parts = set(args.parts.split(","))
    results = json.loads(args.results.read_text())
    label = args.variant or results["aggregate"]["candidate"]
    params = CrossingConfig(**results["config"]).controller_params_obj(label)
    logs = _logs(args.cache, label)
    print(f"{label}: {len(logs)} flight logs in {args.cache}")
    if "outside" in parts:
        outside(logs)
    if "osc" in parts:
        osc(logs, params)
    if "peaks" in parts:
        peaks(logs, params)
    if "energy" in parts:
        energy(results, label)
    if "misses" in parts:
        misses(results, label)


if __name__ == "__main__":
    main()
