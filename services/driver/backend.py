"""What the driver's loop drives: the `DriverBackend` protocol that the sim backend and the
hardware backend both implement, so the loop (and its motor watchdog) is the same for both.

The loop's use of it, per IMU period: `apply(throttle_norm)` (the motors now), `advance()` (the
next sample), then, if `sample_ok`, `imu_reading()` and (when `has_truth`) `truth()` stamped
with `time_s`. `fault` is a one-line reason while a device does not answer (the service reports
DEGRADED), `counters()` is merged into the heartbeat, and `neutral()` must really be neutral: it
is called on every exit path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np

    from services.driver.physics.imu import ImuReading


@runtime_checkable
class DriverBackend(Protocol):
    has_truth: bool
    """True when `truth()` gives the vehicle's true state (the sim); False on hardware."""
    sample_ok: bool
    """The last `advance()` produced an IMU sample to publish."""
    fault: str | None
    """Why no sample came (a device does not answer), or None."""

    @property
    def time_s(self) -> float:
        """The vehicle clock: the stamp of the current sample."""
        ...

    def advance(self) -> None: ...

    def imu_reading(self) -> ImuReading: ...

    def truth(self) -> dict[str, object]:
        """The `VehicleTruth` fields (without the header); called only when `has_truth`."""
        ...

    def apply(self, throttle_norm: np.ndarray | tuple[float, ...]) -> None: ...

    def neutral(self) -> None: ...

    def counters(self) -> dict[str, int]: ...
