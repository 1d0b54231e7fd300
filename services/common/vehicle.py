"""Vehicle description shared by sim and controller: mass properties, drag, thruster geometry.

Pure: no zenoh, no rerun, no wall clock. Frames: body FRD (x forward, y right, z down) with the
origin at the centre of buoyancy (CB); world NED. Defaults are the GT-MAB set of
`physics.md`; each field says whether it is IDENTIFIED (fitted from swing experiments), MEASURED
(bench data), CODE (a constant in public GT lab code) or ASSUMED (an engineering estimate).

Motor order and mounting (the contract between the mixer and the physics):

    index  name         position (body, m)       thrust direction (unit)      sign
    0      front_right  (+l, +l, r2)             (+1, -1, 0)/sqrt2            one way, 0..Tmax_h
    1      front_left   (+l, -l, r2)             (+1, +1, 0)/sqrt2            one way
    2      rear_left    (-l, -l, r2)             (-1, +1, 0)/sqrt2            one way
    3      rear_right   (-l, +l, r2)             (-1, -1, 0)/sqrt2            one way
    4      vert_left    (0, -lv, r2)             (0, 0, -1) (up)              Tmax_v_up / Tmax_v_dn
    5      vert_right   (0, +lv, r2)             (0, 0, -1) (up)

with l = r3 / sqrt(2). Pairs: 0+1 forward, 2+3 backward, 1+2 right (+y), 0+3 left (-y),
1+3 a pure +yaw couple (nose right, +z body rate), 0+2 a pure -yaw couple.
Motor commands are normalised: horizontal motors 0..1 of Tmax_h, vertical motors -1..1 where +1 is
Tmax_v_up upwards and -1 is Tmax_v_dn reversed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from services.common.config import read_toml

MOTOR_NAMES: tuple[str, ...] = (
    "front_right",
    "front_left",
    "rear_left",
    "rear_right",
    "vert_left",
    "vert_right",
)
N_MOTORS = 6
HORIZONTAL_MOTORS = (0, 1, 2, 3)
VERTICAL_MOTORS = (4, 5)

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3NonNeg = tuple[NonNegative, NonNegative, NonNegative]


class VehicleParams(BaseModel):
    """Physical parameters of one blimp (SI units). One file under deploy/vehicles/ per vehicle."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field("gt-mab", description="Vehicle type name, for logs.")
    g_m_s2: Positive = Field(9.81, description="Gravity, m/s^2.")
    rho_air_kg_m3: Positive = Field(1.161, description="Air density, kg/m^3.")
    envelope_diameter_m: Positive = Field(0.70, description="Oblate saucer envelope. MEASURED.")
    envelope_height_m: Positive = Field(0.44, description="Envelope height. MEASURED.")
    gondola_height_m: Positive = Field(0.04, description="Gondola height. MEASURED.")
    mass_kg: Positive = Field(
        0.1249, description="Total rigid-body mass, neutrally buoyant. IDENTIFIED."
    )
    r1_m: Positive = Field(0.09705, description="CG below CB. IDENTIFIED.")
    r2_m: Positive = Field(0.26, description="Thruster plane below CB. IDENTIFIED.")
    inertia_cg_kg_m2: tuple[Positive, Positive, Positive] = Field(
        (0.005821, 0.005821, 0.005821),
        description="Ix, Iy about the CG: IDENTIFIED; Iz: ASSUMED (geometric estimate ~0.004).",
    )
    added_mass_kg: Vec3NonNeg = Field(
        (0.0466, 0.0466, 0.0545), description="Added mass mAx, mAy, mAz. CODE."
    )
    linear_drag_n_s_m: Vec3NonNeg = Field(
        (0.0125, 0.0125, 0.048), description="Dv along x, y, z, N s/m. CODE."
    )
    quadratic_drag_n_s2_m2: Vec3NonNeg = Field(
        (0.07, 0.07, 0.11), description="Dq along x, y, z, N s^2/m^2. ASSUMED."
    )
    rotational_drag_n_m_s: Vec3NonNeg = Field(
        (0.00098, 0.00098, 0.00098),
        description="Dw roll, pitch, yaw, N m s/rad. IDENTIFIED (roll/pitch), CODE (yaw). The yaw "
        "drag of the thruster ring, Dvx r3^2, is added by the model (the paper's rotation model).",
    )
    descent_coeff_n_s2_m2: NonNegative = Field(
        0.01, description="k_B, world-down force k_B v_h^2 in horizontal flight. ASSUMED."
    )
    r3_m: Positive = Field(0.053, description="Corner thruster distance from the z axis. CODE.")
    lv_m: Positive = Field(0.05, description="Vertical thruster distance from the x axis. ASSUMED.")
    tmax_h_n: Positive = Field(0.0594, description="Max thrust per horizontal thruster. MEASURED.")
    tmax_v_up_n: Positive = Field(
        0.0454, description="Max upward thrust per vertical thruster. MEASURED."
    )
    tmax_v_dn_n: Positive = Field(
        0.0183, description="Max reversed thrust per vertical thruster. MEASURED."
    )
    motor_lag_s: Positive = Field(0.05, description="First-order motor lag tau_m. ASSUMED.")
    buoyancy_trim_n: Finite = Field(0.0, description="dB_trim: buoyancy minus weight, N. ASSUMED.")
    imu_rate_hz: Positive = Field(
        100.0, description="IMU sample rate. ASSUMED (BNO055 fuses at 100 Hz)."
    )
    gyro_noise_rad_s_sqrt_hz: NonNegative = Field(
        2.4e-4, description="Gyro white noise density. ASSUMED."
    )
    gyro_bias_max_rad_s: NonNegative = Field(
        math.radians(0.5), description="Gyro bias drawn uniformly up to this per axis. ASSUMED."
    )
    accel_noise_m_s2_sqrt_hz: NonNegative = Field(
        2.0e-3, description="Accelerometer noise density. ASSUMED."
    )
    accel_bias_max_m_s2: NonNegative = Field(0.02, description="Accelerometer bias bound. ASSUMED.")
    attitude_noise_rad: NonNegative = Field(
        math.radians(1.0), description="Noise of the fused attitude output (BNO055-like). ASSUMED."
    )

    @property
    def corner_offset_m(self) -> float:
        """l = r3/sqrt(2): x and y offset of each corner thruster."""
        return self.r3_m / math.sqrt(2.0)


def thruster_positions_m(p: VehicleParams) -> np.ndarray:
    """(6, 3) thruster positions in body axes about the CB, metres, in motor order."""
    c, lv, r2 = p.corner_offset_m, p.lv_m, p.r2_m
    return np.array(
        [
            [+c, +c, r2],
            [+c, -c, r2],
            [-c, -c, r2],
            [-c, +c, r2],
            [0.0, -lv, r2],
            [0.0, +lv, r2],
        ]
    )


def thruster_directions() -> np.ndarray:
    """(6, 3) unit thrust directions in body axes for a positive command, in motor order."""
    s = 1.0 / math.sqrt(2.0)
    return np.array(
        [
            [+s, -s, 0.0],
            [+s, +s, 0.0],
            [-s, +s, 0.0],
            [-s, -s, 0.0],
            [0.0, 0.0, -1.0],
            [0.0, 0.0, -1.0],
        ]
    )


def allocation_matrix(p: VehicleParams) -> np.ndarray:
    """(6, 6) body wrench [Fx, Fy, Fz, Mx, My, Mz] about the CB per newton of each thruster.

    Column i is [a_i; p_i x a_i]: moments come from cross products, never hand-picked lever arms.
    """
    pos = thruster_positions_m(p)
    dirs = thruster_directions()
    return np.vstack([dirs.T, np.cross(pos, dirs).T])


def thrust_limits_n(p: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Per-motor thrust bounds (lower, upper) in newtons along each thruster's direction."""
    lo = np.array([0.0, 0.0, 0.0, 0.0, -p.tmax_v_dn_n, -p.tmax_v_dn_n])
    hi = np.array([p.tmax_h_n] * 4 + [p.tmax_v_up_n] * 2)
    return lo, hi


def command_to_thrust_n(p: VehicleParams, command_norm: np.ndarray) -> np.ndarray:
    """Normalised motor commands (see module doc) to thrust in newtons, saturated to the limits."""
    c = np.asarray(command_norm, dtype=float)
    out = np.empty_like(c)
    out[..., :4] = np.clip(c[..., :4], 0.0, 1.0) * p.tmax_h_n
    v = np.clip(c[..., 4:], -1.0, 1.0)
    out[..., 4:] = np.where(v >= 0.0, v * p.tmax_v_up_n, v * p.tmax_v_dn_n)
    return out


def thrust_to_command_norm(p: VehicleParams, thrust_n: np.ndarray) -> np.ndarray:
    """Inverse of command_to_thrust_n (thrust is clipped to the limits first)."""
    t = np.asarray(thrust_n, dtype=float)
    out = np.empty_like(t)
    out[..., :4] = np.clip(t[..., :4] / p.tmax_h_n, 0.0, 1.0)
    v = t[..., 4:]
    out[..., 4:] = np.where(
        v >= 0.0, np.minimum(v / p.tmax_v_up_n, 1.0), np.maximum(v / p.tmax_v_dn_n, -1.0)
    )
    return out


class VehicleParamsError(ValueError):
    """A vehicle parameter file that cannot be used; the message is one line for the CLI."""


def load_vehicle_params(path: str | Path) -> VehicleParams:
    """Read a TOML vehicle file (keys as VehicleParams fields); unknown keys are an error."""
    path = Path(path)
    data = read_toml(path, VehicleParamsError)
    data.pop("hardware", None)  # the gondola's wiring: services/driver/hardware/config.py
    try:
        return VehicleParams.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "(root)"
        raise VehicleParamsError(
            f"{path}: {loc}: {first['msg']} ({exc.error_count()} error(s))"
        ) from exc
