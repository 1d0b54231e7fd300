"""`blimp bench`: every speed figure of the project, measured side by side with its target.

Modules: latency (pilot event -> motor command against a raw zenoh echo, both topologies),
controller_step, physics, session (a watched `blimp sim`: loop jitter, CPU, RSS), telemetry
(throughput and lag), raw_echo (the baseline process), processes (topologies), machine (/proc
and versions), schema (the JSON report's pydantic model), figures (figures, targets, the
table), groups (what each group measures), runner (the run and the command).
"""

from __future__ import annotations

from typing import Any

__all__ = ["BenchArgumentError", "main", "run_bench"]


def __getattr__(name: str) -> Any:
    # Lazy, so `python -m lab.bench.<module>` does not import every bench first.
    if name in __all__:
        from lab.bench import runner

        return getattr(runner, name)
    raise AttributeError(name)
