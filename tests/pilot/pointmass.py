"""A trivial kinematic blimp the synthetic-pilot tests fly: first-order speed and turn-rate
responses to the sticks, and a loop that flies a pilot through a ring with it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lab.pilots.scene import PerceivedState, TargetRing
from lab.pilots.synthetic import SyntheticPilot
from services.pilot.inputs import Sticks

DT_S = 0.02
RING_AHEAD = TargetRing(centre_ned_m=(5.0, 0.0, 0.0), radius_m=0.4)


def still(x_m: float = 0.0, yaw_rad: float = 0.0) -> PerceivedState:
    return PerceivedState((x_m, 0.0, 0.0), (0.0, 0.0, 0.0), yaw_rad)


@dataclass
class PointMass:
    """A trivial kinematic blimp: first-order speed and turn-rate responses to the sticks."""

    speed_max_m_s: float = 0.5
    yaw_rate_max_rad_s: float = 0.5
    tau_s: float = 1.5
    position_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw_rad: float = 0.0
    u_m_s: float = 0.0
    v_m_s: float = 0.0
    w_m_s: float = 0.0
    r_rad_s: float = 0.0

    def state(self) -> PerceivedState:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        vel = (self.u_m_s * c - self.v_m_s * s, self.u_m_s * s + self.v_m_s * c, self.w_m_s)
        p = self.position_m
        return PerceivedState((p[0], p[1], p[2]), vel, self.yaw_rad, self.r_rad_s)

    def step(self, sticks: Sticks, dt_s: float) -> None:
        k = dt_s / self.tau_s
        self.u_m_s += (self.speed_max_m_s * sticks.surge_norm - self.u_m_s) * k
        self.v_m_s += (0.6 * self.speed_max_m_s * sticks.sway_norm - self.v_m_s) * k
        self.w_m_s += (-0.6 * self.speed_max_m_s * sticks.heave_norm - self.w_m_s) * k
        self.r_rad_s += (self.yaw_rate_max_rad_s * sticks.yaw_norm - self.r_rad_s) * k
        vel = self.state().velocity_ned_m_s
        self.yaw_rad += self.r_rad_s * dt_s
        for i in range(3):
            self.position_m[i] += vel[i] * dt_s


def fly(pilot: SyntheticPilot, ring: TargetRing, limit_s: float = 90.0) -> float | None:
    """Time at which the point mass passes through the ring, or None."""
    body = PointMass()
    t_s = 0.0
    while t_s < limit_s:
        before = body.state().position_ned_m
        body.step(pilot.command(t_s, body.state()), DT_S)
        if ring.crossed(before, body.state().position_ned_m):
            return t_s
        t_s += DT_S
    return None
