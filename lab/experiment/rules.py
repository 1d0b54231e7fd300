"""The rules of every measure and their limits, printed at the top of each metrics.md.

One text, formatted from the experiment's own constants (metrics.py and the modules beside it),
so that what the tables say a measure is and what the code computes cannot drift apart.
"""

from __future__ import annotations

from lab.experiment.metrics import (
    AUTO_ACTION_TOL,
    FAST_TURN_RAD_S,
    HUMAN_WINDOW_S,
    PERCEPTION_THRESHOLD_RAD_S,
    RELEASE_SETTLE_S,
    STICK_EVENT_NORM,
    STICK_SMOOTHING_S,
    STOP_ALLOWANCE_S,
    SWING_PERIOD_S,
)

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
