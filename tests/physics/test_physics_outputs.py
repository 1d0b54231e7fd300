"""The plot and bench entry points produce what the CLI will show."""

from __future__ import annotations

from pathlib import Path

from lab.bench.physics import run_physics_bench
from lab.physics.plots import main, make_physics_plots


def test_plots_are_written(tmp_path: Path) -> None:
    paths = make_physics_plots(tmp_path / "out")
    assert [p.name for p in paths] == ["free_swing.png", "forward_step.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plots_module_entry_point(tmp_path: Path) -> None:
    assert main([str(tmp_path)]) == 0
    assert (tmp_path / "free_swing.png").exists()
    assert main([]) == 2


def test_bench_returns_positive_figures() -> None:
    result = run_physics_bench(single_steps=20, batch_n=4, batch_steps=5, repeats=1)
    assert result["batch_n"] == 4
    for key in ("single_step_us", "single_realtime_factor", "batch_step_us",
                "batch_realtime_factor_aggregate"):
        assert result[key] > 0
