"""`blimp experiment crossing|tradeoff`: the options checked and turned into a request of
`lab.experiment.runner`, which flies, measures and writes the results."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from services.cli.common import (
    CliError,
    guarded,
)


def check_run_size(seeds: int, jobs: int, duration_max: float) -> None:
    """The options both experiments share: seeds, worker processes, the longest flight."""
    if seeds < 1:
        raise CliError("--seeds must be at least 1")
    if not 1 <= jobs <= 64:
        raise CliError("--jobs must be in 1..64")
    if not 0 < duration_max <= 600:
        raise CliError("--duration-max must be in (0, 600] s")


def _int_list(text: str, option: str) -> tuple[int, ...]:
    try:
        values = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise CliError(f"{option} {text!r}: use comma-separated numbers, e.g. 1,2,3") from None
    if not values:
        raise CliError(f"{option} {text!r}: give at least one")
    return values


def _param_dict(param: list[str] | None) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in param or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CliError(f"--param {item!r}: use KEY=VALUE")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            raise CliError(f"--param {item!r}: VALUE must be JSON (a number, true, ...)") from None
    return out


def _name_list(text: str, option: str) -> tuple[str, ...]:
    values = tuple(x.strip().lower() for x in text.split(",") if x.strip())
    if not values:
        raise CliError(f"{option} {text!r}: give at least one")
    return values


def experiment_crossing(
    out: Annotated[Path, typer.Option(help="Results folder.")] = Path("results/crossing"),
    seeds: Annotated[int, typer.Option(help="Seeds per participant, pilot kind and mode (0..N-1).")] = 10,
    participants: Annotated[str, typer.Option(help="Synthetic participants, e.g. 1,2,3.")] = "1,2,3",
    modes: Annotated[str, typer.Option(help="Variants to fly (lab/experiment/variants.py).")] = "manual,assist,assist-literal,assist_turn,continuous",
    pilots: Annotated[str, typer.Option(help="Pilot kinds: discrete, analog, analog-no-persistence.")] = "discrete,analog,analog-no-persistence",
    transport: Annotated[str, typer.Option(help="inprocess (fast) or zenoh (blimp sim --lockstep per flight).")] = "inprocess",
    rerun: Annotated[bool, typer.Option("--rerun/--no-rerun", help="Write runs/<name>.rrd per flight.")] = False,
    duration_max: Annotated[float, typer.Option(help="Longest flight, s (sim time).")] = 60.0,
    rings: Annotated[str, typer.Option(help="single (one ring, 29 deg of turn) or hard (seed s flies ring s % 6: 35-120 deg of turn at 4-8 m).")] = "single",
    param: Annotated[list[str] | None, typer.Option("--param", help="Controller parameter KEY=VALUE (JSON value), repeatable; default: the defaults.")] = None,
    manoeuvres: Annotated[bool, typer.Option("--manoeuvres/--no-manoeuvres", help="Also fly the turn-authority and stick-sweep scripts.")] = True,
    manoeuvre_seeds: Annotated[int, typer.Option(help="Plant seeds per scripted manoeuvre.")] = 2,
    manoeuvre_modes: Annotated[str | None, typer.Option(help="Variants of the manoeuvres (default: every variant of --modes' defaults and assist_rate).")] = "manual,assist,assist-literal,assist_rate,assist_turn,continuous",
    jobs: Annotated[int, typer.Option(help="Worker processes for in-process flights.")] = 1,
    candidate: Annotated[str | None, typer.Option(help="The variant the targets judge (default: the default assisted mode).")] = None,
    cache: Annotated[Path | None, typer.Option(help="Keep each flight's metrics here as it lands; resume from it (one commit's code only).")] = None,
) -> None:
    """The paper's ring-crossing experiment: synthetic pilots fly every variant through a ring."""

    def main() -> int:
        from pydantic import ValidationError

        from lab.experiment.crossing import CrossingConfig
        from lab.experiment.runner import CrossingRequest, crossing_command
        from lab.experiment.variants import VARIANTS

        if transport not in ("inprocess", "zenoh"):
            raise CliError(f"--transport {transport!r}: use inprocess or zenoh")
        check_run_size(seeds, jobs, duration_max)
        if rings not in ("single", "hard"):
            raise CliError(f"--rings {rings!r}: use single or hard")
        if manoeuvre_seeds < 1:
            raise CliError("--manoeuvre-seeds must be at least 1")
        mode_list = _name_list(modes, "--modes")
        bad = [m for m in mode_list if m not in VARIANTS]
        if bad:
            raise CliError(f"--modes {modes!r}: use {', '.join(VARIANTS)}")
        man_list = None if manoeuvre_modes is None else _name_list(manoeuvre_modes,
                                                                   "--manoeuvre-modes")
        if man_list is not None and any(m not in VARIANTS for m in man_list):
            raise CliError(f"--manoeuvre-modes {manoeuvre_modes!r}: use {', '.join(VARIANTS)}")
        if candidate is not None and candidate not in mode_list:
            raise CliError(f"--candidate {candidate!r}: must be one of the --modes flown")
        try:
            cfg = CrossingConfig(participants=_int_list(participants, "--participants"),
                                 modes=mode_list, pilot_kinds=_name_list(pilots, "--pilots"),
                                 seeds=seeds, max_flight_s=duration_max, ring_set=rings,
                                 controller_params=_param_dict(param))
            for label in cfg.modes:
                cfg.controller_params_obj(label)
        except ValidationError as exc:
            raise CliError(f"experiment: {exc.errors()[0]['msg']}") from None
        except ValueError as exc:
            raise CliError(f"--param: {exc}") from None
        argv = ("--out", str(out), "--seeds", str(seeds), "--participants", participants,
                "--modes", modes, "--pilots", pilots, "--transport", transport,
                "--rerun" if rerun else "--no-rerun", "--duration-max", f"{duration_max:g}",
                "--rings", rings,
                *(a for item in param or [] for a in ("--param", item)),
                "--manoeuvres" if manoeuvres else "--no-manoeuvres",
                *(("--manoeuvre-seeds", str(manoeuvre_seeds)) if manoeuvres else ()),
                *(("--manoeuvre-modes", manoeuvre_modes) if manoeuvres and manoeuvre_modes
                  else ()),
                *(("--candidate", candidate) if candidate else ()))
        return crossing_command(CrossingRequest(
            config=cfg, out=out, transport=transport, rerun=rerun, manoeuvres=manoeuvres,
            manoeuvre_seeds=manoeuvre_seeds, manoeuvre_modes=man_list, jobs=jobs,
            candidate=candidate,
            argv=argv, cache_dir=cache), typer.echo)

    guarded(main)


def experiment_tradeoff(
    out: Annotated[Path, typer.Option(help="Results folder.")] = Path("results/tradeoff"),
    seeds: Annotated[int, typer.Option(help="Seeds per participant and sweep point.")] = 4,
    participants: Annotated[str, typer.Option(help="Synthetic participants, e.g. 1,2,3.")] = "1,2,3",
    pilots: Annotated[str, typer.Option(help="Pilot kinds (discrete, analog, analog-no-persistence).")] = "analog",
    duration_max: Annotated[float, typer.Option(help="Longest flight, s (sim time).")] = 60.0,
    jobs: Annotated[int, typer.Option(help="Worker processes.")] = 1,
    points: Annotated[str | None, typer.Option(help="Only these sweep points (labels), comma-separated.")] = None,
    reuse: Annotated[list[Path] | None, typer.Option("--reuse", help="Results file (metrics.json / tradeoff.json) whose identical flights are reused, repeatable.")] = None,
    cache: Annotated[Path | None, typer.Option(help="Flight cache shared with `crossing --cache` (one commit's code only).")] = None,
) -> None:
    """Automatic action outside the human windows vs damping and ring time, per law and setting."""

    def main() -> int:
        from pydantic import ValidationError

        from lab.experiment.crossing import CrossingConfig
        from lab.experiment.runner import ReuseError, TradeoffRequest, tradeoff_command

        check_run_size(seeds, jobs, duration_max)
        try:
            cfg = CrossingConfig(participants=_int_list(participants, "--participants"),
                                 pilot_kinds=_name_list(pilots, "--pilots"), seeds=seeds,
                                 max_flight_s=duration_max)
        except ValidationError as exc:
            raise CliError(f"experiment: {exc.errors()[0]['msg']}") from None
        from lab.experiment.tradeoff import default_sweep

        labels = None if points is None else _name_list(points, "--points")
        known = [p.label for p in default_sweep()]
        if labels is not None and any(x not in known for x in labels):
            raise CliError(f"--points {points!r}: use {', '.join(known)}")
        for path in reuse or []:
            if not path.is_file():
                raise CliError(f"--reuse {path}: no such file")
        argv = ("--out", str(out), "--seeds", str(seeds), "--participants", participants,
                "--pilots", pilots, "--duration-max", f"{duration_max:g}",
                *(("--points", points) if points else ()),
                *(a for p in reuse or [] for a in ("--reuse", str(p))))
        try:
            return tradeoff_command(TradeoffRequest(
                config=cfg, out=out, jobs=jobs, argv=argv, labels=labels,
                reuse=tuple(reuse or ()), cache_dir=cache), typer.echo)
        except ReuseError as exc:
            raise CliError(f"--reuse: {exc}") from None

    guarded(main)
