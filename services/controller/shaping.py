"""Input shaping of the pilot's own command against the swing: a zero-vibration (ZV) shaper.

The bottom-heavy blimp is a lightly damped pendulum (period 1.43 s, damping ratio ~0.02): any
step of planar force or of turn rate (a turn banks the blimp by ~asin(u r / g)) rings it for over
10 s. A ZV shaper splits each command change into two steps half a damped period apart,
weighted 1/(1+K) and K/(1+K) with K = exp(-zeta pi / sqrt(1 - zeta^2)): the swing the first
starts, the second cancels. It depends on the sticks alone (no measured state), so it is part of
the pilot's fixed stick map, not automatic action; its price is that half of each change arrives
0.72 s later. Pure: time is the sample time passed in.
"""

from __future__ import annotations

import math
from collections import deque

from services.common.vehicle import VehicleParams


def swing_of(vehicle: VehicleParams) -> tuple[float, float]:
    """(period s, damping ratio) of the pitch pendulum, from the vehicle's parameters: restoring
    m g r1 on the inertia about the CG plus what the free translation adds through the added
    mass, m r1^2 mAx / (m + mAx); damping Dw_y (1.43 s and 0.018 with the defaults)."""
    m, r1 = vehicle.mass_kg, vehicle.r1_m
    added = vehicle.added_mass_kg[0]
    inertia = vehicle.inertia_cg_kg_m2[1] + m * r1 * r1 * added / (m + added)
    stiffness = m * vehicle.g_m_s2 * r1
    omega = math.sqrt(stiffness / inertia)
    zeta = vehicle.rotational_drag_n_m_s[1] / (2.0 * math.sqrt(stiffness * inertia))
    return 2.0 * math.pi / (omega * math.sqrt(1.0 - zeta * zeta)), zeta


def zv_impulses(period_s: float, damping_ratio: float) -> tuple[float, float, float]:
    """(first weight, second weight, delay s) of the ZV shaper for a pendulum of damped period
    `period_s`."""
    root = math.sqrt(1.0 - damping_ratio * damping_ratio)
    k = math.exp(-damping_ratio * math.pi / root)
    return 1.0 / (1.0 + k), k / (1.0 + k), period_s / 2.0


class ZvShaper:
    """Shapes one scalar command: out(t) = a1 x(t) + a2 x(t - delay)."""

    __slots__ = ("_a1", "_a2", "_delay_s", "_history", "_held")

    def __init__(self, period_s: float, damping_ratio: float, value: float = 0.0) -> None:
        self._history: deque[tuple[float, float]] = deque()
        self.retune(period_s, damping_ratio)
        self.reset(value)

    def retune(self, period_s: float, damping_ratio: float) -> None:
        """New pendulum; the history is kept (no step in the output for the same input)."""
        self._a1, self._a2, self._delay_s = zv_impulses(period_s, damping_ratio)

    def reset(self, value: float = 0.0) -> None:
        """As if `value` had been commanded forever (a bumpless start from the current stick)."""
        self._history.clear()
        self._held = value

    @property
    def delay_s(self) -> float:
        return self._delay_s

    def update(self, t_s: float, value: float) -> float:
        self._history.append((t_s, value))
        # The delayed term: the latest sample at or before t - delay (older ones are dropped).
        cutoff = t_s - self._delay_s + 1e-9
        while self._history and self._history[0][0] <= cutoff:
            self._held = self._history.popleft()[1]
        return self._a1 * value + self._a2 * self._held
