"""The figures of one bench group, the targets they are judged by, and the table they print as.

A figure is one number with its unit, an optional target (`le`, `ge`, `zero`) and the load
average its run started under, so a number read later says how busy the machine was.
"""

from __future__ import annotations

import math

from lab.bench.machine import load_average
from lab.bench.schema import Figure, GroupResult, Target


class Figures:
    """Collects the figures of one group, each stamped with the load its run started under."""

    def __init__(self, group: str) -> None:
        self.group = group
        self.items: list[Figure] = []
        self.load_1min = load_average()[0]

    def mark_load(self) -> None:
        self.load_1min = load_average()[0]

    def add(self, key: str, label: str, value: float | int | None, unit: str,
            target: Target | None = None, ratio: bool = False) -> None:
        if isinstance(value, float) and not math.isfinite(value):
            value = None  # not measured (e.g. no samples): no number, no verdict
        met = None
        if target is not None and value is not None:
            met = target.met(float(value))
        self.items.append(Figure(key=f"{self.group}.{key}", label=label, value=value, unit=unit,
                                 target=target, met=met, ratio=ratio, load_1min=self.load_1min))


def le(v: float, why: str = "") -> Target:
    return Target(op="<=", value=v, why=why)


def ge(v: float, why: str = "") -> Target:
    return Target(op=">=", value=v, why=why)


def zero(why: str = "") -> Target:
    return Target(op="==", value=0, why=why)


def format_value(value: float | int | None) -> str:
    """Integers as integers; other values with three significant figures (no '256.000')."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if math.isnan(value):
        return "n/a"
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    if abs(value) >= 100:
        return f"{value:.0f}"
    return f"{value:.3g}"


def format_group(result: GroupResult) -> str:
    l0, l1 = result.load_start, result.load_end
    lines = [f"{result.group}  ({result.wall_s:.0f} s, load {l0[0]:.2f} -> {l1[0]:.2f})"]
    if result.error:
        lines.append(f"  error: {result.error}")
    rows = [(f.label, format_value(f.value) + (f" {f.unit}" if f.unit else ""),
             f.target.text() + (f" {f.unit}" if f.unit and f.unit != "x" else
                                ("x" if f.unit == "x" else "")) if f.target else "",
             "" if f.met is None else ("met" if f.met else "MISSED"))
            for f in result.figures]
    if rows:
        w0 = max(len(r[0]) for r in rows)
        w1 = max(len(r[1]) for r in rows)
        w2 = max(len(r[2]) for r in rows)
        for label, value, target, met in rows:
            lines.append(f"  {label:<{w0}}  {value:>{w1}}  {target:<{w2}}  {met}".rstrip())
    for note in result.notes:
        lines.append(f"  note: {note}")
    return "\n".join(lines)
