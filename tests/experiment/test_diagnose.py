"""The diagnostics' rebuilt stick-map reference follows the law's documented rule."""

from __future__ import annotations

import numpy as np

from lab.experiment.diagnose import rate_reference


def test_rate_reference_ramps_at_the_limit_then_settles_on_the_request():
    t = np.arange(0.0, 4.0, 0.01)
    yaw = np.where(t >= 0.5, 1.0, 0.0)
    ref = rate_reference(t, yaw, full_rate=0.4, tau_s=0.25, accel_max=0.5)
    assert np.all(ref[t < 0.5] == 0.0)
    slope = np.diff(ref) / np.diff(t)
    assert slope.max() <= 0.5 + 1e-9  # never faster than the acceleration limit
    assert abs(ref[t >= 3.5][0] - 0.4) < 0.01  # at the requested rate a few time constants later
    back = rate_reference(t, np.where(t >= 0.5, -1.0, 0.0), 0.4, 0.25, 0.5)
    assert np.allclose(back, -ref)
