"""The machine-readable result of `blimp bench --json FILE`: its schema is this pydantic model.

`python -m lab.bench.schema` prints the JSON Schema (docs/bench/bench.schema.json is that
output, checked by the tests). Runs on different machines and versions compare figure by figure
through `Figure.key`, which stays stable across versions.
"""

from __future__ import annotations

import json
import operator
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

SCHEMA_VERSION = 1
Group = Literal["latency", "loop", "sim", "telemetry", "mavlink", "soak"]
GROUPS: tuple[Group, ...] = ("latency", "loop", "sim", "telemetry", "mavlink", "soak")
_OPS = {"<=": operator.le, ">=": operator.ge, "==": operator.eq, "<": operator.lt}


class Target(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    op: Literal["<=", ">=", "==", "<"] = Field(description="How the value must compare.")
    value: float = Field(description="The bound, in the figure's unit.")
    why: str = Field("", description="Where the bound comes from.")

    def met(self, value: float) -> bool:
        return bool(_OPS[self.op](value, self.value))

    def text(self) -> str:
        bound = int(self.value) if float(self.value).is_integer() else self.value
        return f"{self.op} {bound}"


class Figure(BaseModel):
    """One measured number, with its unit, its target (if any) and the load it ran under."""

    model_config = ConfigDict(extra="forbid")

    key: str = Field(description="Stable id, e.g. 'latency.peers.ours_p50_ms'.")
    label: str = Field(description="What was measured, for the table.")
    value: float | int | None = Field(description="The figure (ints stay ints: counts, bytes); "
                                      "null when it could not be measured in this run.")
    unit: str = Field(description="Unit of value; 'x' for a ratio, '' for a count.")
    target: Target | None = None
    met: bool | None = Field(None, description="value meets target; null when no target.")
    ratio: bool = Field(False, description="A ratio of two figures measured side by side "
                        "(comparable across machines and loads).")
    load_1min: float = Field(description="1-minute load average when the figure's run started.")


class GroupResult(BaseModel):
    model_config = ConfigDict(extra="forbid")

    group: Group
    wall_s: float = Field(description="Wall time of the whole group, s.")
    load_start: tuple[float, float, float] = Field(description="Load average (1, 5, 15 min).")
    load_end: tuple[float, float, float]
    figures: list[Figure] = Field(default_factory=list)
    details: dict[str, Any] = Field(default_factory=dict,
                                    description="Raw numbers behind the figures (free form).")
    notes: list[str] = Field(default_factory=list, description="What bounds what; limits.")
    error: str | None = Field(None, description="Set when the group failed to run.")


class Machine(BaseModel):
    model_config = ConfigDict(extra="forbid")

    cores: int = Field(description="os.cpu_count().")
    cpu_model: str
    memory_bytes: int
    platform: str
    python: str
    packages: dict[str, str] = Field(description="Distribution name -> version.")
    load_start: tuple[float, float, float] = Field(description="Load average at the start.")
    load_end: tuple[float, float, float] = Field(description="Load average at the end.")


class BenchReport(BaseModel):
    """Everything one `blimp bench` run measured."""

    model_config = ConfigDict(extra="forbid")

    schema_version: int = SCHEMA_VERSION
    command: str = Field(description="The command line that produced this report.")
    git_commit: str | None = None
    started_utc: str
    finished_utc: str
    quick: bool
    machine: Machine
    groups: list[GroupResult]

    def figures(self) -> dict[str, Figure]:
        return {f.key: f for g in self.groups for f in g.figures}


def json_schema_text() -> str:
    return json.dumps(BenchReport.model_json_schema(), indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    print(json_schema_text(), end="")
