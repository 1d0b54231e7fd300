"""Measure the flight laws in process on the project's plant (not a test: prints tables).

    PYTHONPATH=. .venv/bin/python -m lab.measure.measure_laws [--seeds 10] [--no-pilots]

A) Turn authority: surge 0.4, yaw held 4 s at 0.3 / 0.6 / 1.0 (noisy IMU, seeds 0..N-1):
   heading change over the hold and steady rate (mean truth omega_z over its last second).
B) Release: surge 0.4 + full yaw held 4 s, then all sticks centred: 3 s later, over one swing
   period (1.43 s), the pitch swing (half peak-to-peak around its moving average) and max
   |omega_z|, from the plant's truth.
C) The analog-stick pilot (lab/pilots/kinds.py `analog`, participants 1-3, seeds 0..N-1),
   flown with lab/experiment/crossing.run_flight_in_process: share of windows that reach
   their stabilising phase, and share of windows whose last sample has truth |omega_z - r_cmd|
   < 0.05 rad/s, r_cmd being the rate the stick asks in that mode (yaw * max rate; 0 for the
   paper's ASSIST, whose stick asks a torque and whose windows aim at omega_z = 0). Both from the
   logged phases, sticks and the plant's truth, not from the controller's own diagnostics.
Numbers are medians over seeds (max in brackets where a bound matters).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass

import numpy as np

from lab.closed_loop import SWING_PERIOD_S, run_closed_loop, swing_amplitude_rad
from schemas.common import Mode
from services.controller.params import ControllerParams, apply_param_update
from services.controller.presets import PRESETS


@dataclass(frozen=True)
class Variant:
    label: str
    mode: Mode
    values: tuple[tuple[str, object], ...] = ()

    def params(self) -> ControllerParams:
        return apply_param_update(ControllerParams(), dict(self.values))

    def rate_per_stick(self) -> float:
        p = self.params()
        return {
            Mode.ASSIST_TURN: p.turn.max_yaw_rate_rad_s,
            Mode.ASSIST_RATE: p.assist_rate.max_yaw_rate_rad_s,
            Mode.CONTINUOUS: p.continuous.max_yaw_rate_rad_s,
        }.get(self.mode, 0.0)


VARIANTS = (
    Variant("MANUAL", Mode.MANUAL),
    Variant("ASSIST", Mode.ASSIST),  # the paper, literally: one window per command event
    Variant("ASSIST held-repeat", Mode.ASSIST, tuple(PRESETS["held-repeat"].items())),
    Variant("ASSIST paper preempt", Mode.ASSIST, (("window.protected_s", 0.0),)),
    Variant("ASSIST_RATE", Mode.ASSIST_RATE),
    Variant("ASSIST_TURN", Mode.ASSIST_TURN),
    # ASSIST_TURN's own window policy is turn.hand_back (window.hand_back is ASSIST's)
    Variant("ASSIST_TURN literal", Mode.ASSIST_TURN, (("turn.hand_back", "literal"),)),
    Variant("CONTINUOUS", Mode.CONTINUOUS),
)


def turn_and_release(v: Variant, seeds: int) -> dict[str, object]:
    out: dict[str, object] = {}
    for yaw in (0.3, 0.6, 1.0):
        heads, rates, swings, spins = [], [], [], []
        for seed in range(seeds):

            def sticks(t: float, y: float = yaw) -> tuple[float, float, float, float]:
                return (0.4, 0.0, 0.0, y) if 0.5 <= t < 4.5 else (0.0, 0.0, 0.0, 0.0)

            r = run_closed_loop(
                sticks, 9.0, mode=v.mode, params=v.params(), noisy_imu=True, seed=seed
            )
            k0, k1 = int(np.searchsorted(r.t_s, 0.5)), int(np.searchsorted(r.t_s, 4.5))
            heads.append(math.degrees(r.yaw_rad[k1] - r.yaw_rad[k0]))
            rates.append(float(np.mean(r.omega_z_rad_s[r.window(3.5, 4.5)])))
            if yaw == 1.0:
                t0 = 4.5 + 3.0
                swings.append(math.degrees(swing_amplitude_rad(r, t0, t0 + SWING_PERIOD_S)))
                after = r.omega_z_rad_s[r.window(t0, t0 + SWING_PERIOD_S)]
                spins.append(float(np.abs(after).max()))
        out[f"turn {yaw}"] = f"{np.median(heads):5.0f} deg {np.median(rates):.3f} rad/s"
        if yaw == 1.0:
            out["release swing deg"] = f"{np.median(swings):.3f} [{max(swings):.3f}]"
            out["release |wz| rad/s"] = f"{np.median(spins):.4f} [{max(spins):.4f}]"
    return out


def analog_windows(v: Variant, seeds: int) -> dict[str, object]:
    from lab.experiment.crossing import CrossingConfig, run_flight_in_process

    cfg = CrossingConfig(controller_params=dict(v.values))
    rate = v.rate_per_stick()
    reached = ended_ok = windows = passes = flights = 0
    times, wy, wz = [], [], []
    for participant in (1, 2, 3):
        for seed in range(seeds):
            log = run_flight_in_process(cfg, participant, v.mode, seed, pilot_kind="analog")
            flights += 1
            k_end = len(log)
            if log.passed_t_s is not None:
                passes += 1
                times.append(log.passed_t_s)
                k_end = int(np.searchsorted(log.t, log.passed_t_s))
            armed = np.flatnonzero(log.armed[:k_end])
            if armed.size:
                wy.append(float(np.sqrt(np.mean(log.rate[armed, 1] ** 2))))
                wz.append(float(np.sqrt(np.mean(log.rate[armed, 2] ** 2))))
            phase, count = log.phase, log.window_count
            last: dict[int, int] = {}
            stab: set[int] = set()
            for k in armed:
                if phase[k] != 0:
                    last[int(count[k])] = int(k)
                    if phase[k] == 2:
                        stab.add(int(count[k]))
            for c, k in last.items():
                windows += 1
                reached += c in stab
                r_cmd = log.sticks[k, 3] * rate
                ended_ok += abs(log.rate[k, 2] - r_cmd) < 0.05
    out: dict[str, object] = {"rings": f"{passes}/{flights}"}
    if times:
        out["median pass s"] = f"{np.median(times):.1f}"
    out["rms wy"] = f"{np.median(wy):.3f}"
    out["rms wz"] = f"{np.median(wz):.3f}"
    if windows:
        out["windows"] = windows
        out["reach stab"] = f"{100 * reached / windows:.1f} %"
        out["end <0.05"] = f"{100 * ended_ok / windows:.1f} %"
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--no-pilots", action="store_true")
    ap.add_argument("--only", default="", help="comma-separated variant labels")
    ap.add_argument("--set", action="append", default=[], help="NAME=JSON for every variant")
    args = ap.parse_args()
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    extra = tuple((k, json.loads(v)) for k, _, v in (a.partition("=") for a in args.set))
    for v in VARIANTS:
        if only and v.label not in only:
            continue
        v = Variant(v.label, v.mode, v.values + extra)
        row = turn_and_release(v, args.seeds)
        if not args.no_pilots:
            row.update(analog_windows(v, args.seeds))
        print(f"{v.label:20s} " + " | ".join(f"{k}: {val}" for k, val in row.items()), flush=True)


if __name__ == "__main__":
    main()
