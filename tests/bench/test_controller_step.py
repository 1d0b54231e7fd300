"""The controller's step-time budget: median <= 50 us in process (the bench the README quotes)."""

from __future__ import annotations

import pytest

from services.controller.bench import run_controller_bench


@pytest.mark.bench
def test_step_time_budget():
    result = run_controller_bench(n_steps=2000)
    print(f"\ncontroller step: median {result['median_us']:.1f} us, p99 {result['p99_us']:.1f} us")
    for mode in ("assist", "manual", "continuous"):
        assert result[f"{mode}_median_us"] <= 50.0
