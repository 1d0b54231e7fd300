"""The controller step bench runs every flight mode and reports sane figures.

No speed is asserted here (a loaded machine would fail it): the <= 50 us target is checked, and
reported met or missed, by `blimp bench loop`.
"""

from __future__ import annotations

import math

from lab.bench.controller_step import run_controller_bench


def test_step_bench_reports_every_mode():
    result = run_controller_bench(n_steps=300)
    for mode in ("assist", "manual", "continuous"):
        median, p99, worst = (result[f"{mode}_{k}_us"] for k in ("median", "p99", "max"))
        assert all(math.isfinite(v) and v > 0 for v in (median, p99, worst))
        assert median <= p99 <= worst
    assert result["median_us"] == result["assist_median_us"]
