"""Acceptance plots of the physics model (free swing, forward-force step) written as PNG files."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from lab.physics.scenarios import (
    forward_step,
    free_swing,
    oscillation_metrics,
    predicted_trim_pitch_rad,
)
from services.common.vehicle import VehicleParams
from services.driver.physics.model import BlimpModel

FORWARD_FORCE_N = 0.02
PLOT_DURATION_S = 20.0
PLOT_DT_S = 0.005


def make_physics_plots(out_dir: Path, params: VehicleParams | None = None) -> list[Path]:
    """Write free_swing.png and forward_step.png into out_dir; returns their paths."""
    import matplotlib

    # Agg here rather than at import: importing this module must not change a caller's backend.
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = params if params is not None else VehicleParams()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []

    swing = free_swing(BlimpModel(p), math.radians(10.0), PLOT_DURATION_S, PLOT_DT_S)
    pitch = swing.euler_rad[:, 1]
    freq_hz, zeta = oscillation_metrics(swing.t_s, pitch)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(swing.t_s, np.degrees(pitch), lw=1.2)
    ax.set(xlabel="time (s)", ylabel="pitch (deg)",
           title=f"Free swing from 10 deg: {freq_hz:.3f} Hz, damping ratio {zeta:.4f}")
    ax.grid(True, alpha=0.3)
    path = out_dir / "free_swing.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    paths.append(path)

    step = forward_step(BlimpModel(p), FORWARD_FORCE_N, PLOT_DURATION_S, PLOT_DT_S)
    theta0_deg = math.degrees(predicted_trim_pitch_rad(p, FORWARD_FORCE_N))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(step.t_s, np.degrees(step.euler_rad[:, 1]), lw=1.2, label="pitch (motors 0+1)")
    ax.axhline(theta0_deg, color="k", ls="--", lw=1,
               label=f"predicted theta0 = asin(F r2 / (m g r1)) = {theta0_deg:.2f} deg")
    ax.set(xlabel="time (s)", ylabel="pitch (deg)",
           title=f"Forward force step {FORWARD_FORCE_N} N (motor lag {p.motor_lag_s} s, "
                 f"k_B = {p.descent_coeff_n_s2_m2})")
    ax.legend(loc="lower right")
    ax.grid(True, alpha=0.3)
    path = out_dir / "forward_step.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    paths.append(path)
    return paths


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m lab.physics.plots OUT_DIR", file=sys.stderr)
        return 2
    for path in make_physics_plots(Path(argv[0])):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
