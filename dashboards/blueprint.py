"""Dashboard blueprints: the viewer layout as a function of the vehicle ids only, never of data.

Layout: the 3D scene (blimps, trails, rings) and a health panel on the left; one tab per vehicle
on the right with attitude, body rates, pitch against its target with a marker at each window
opening, and the windows: a lane of the last few seconds (individual preemption windows are
readable at any session length) beside the whole-session lanes of mode, failsafe and arming,
and the window counter; then sticks and motors. Plots scroll: each shows the last
`PLOT_WINDOW_S` before the time cursor. Legends are off (they covered the curves); each view's
title says how to read it, and hovering a curve names it. Entity paths are those of
`dashboards.paths`.

`live_layout` is what live viewers are sent of it (`dashboards.sinks`): the entities these views
show, a plot's series merged into one entity (its views list both the file's per-series entities
and the merged one, so one blueprint serves a recording and a live view). The health panel's
rate plot and the counters are in the file only (the summary table is live).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import rerun.blueprint as rrb

from dashboards.paths import (
    RINGS_ROOT,
    VEHICLE_TIME,
    WORLD_ROOT,
    body_path,
    entity_path,
    health_root,
    vehicle_path,
)
from dashboards.sinks import KEEP, LATEST, MERGE, LiveLayout, Route
from schemas.topics import CONTROLLER_STATUS, IMU, MOTOR_COMMAND, PILOT_COMMAND, ROOT, SIM_TRUTH
from services.common.vehicle import MOTOR_NAMES

PLOT_WINDOW_S = 20.0
"""Time-series views show the last this-many seconds before the time cursor."""
WINDOW_LANE_S = 3.0
"""The close-up window lane shows the last this-many seconds: single windows (0.2-0.4 s) read."""
_NO_LEGEND = rrb.PlotLegend(visible=False)
STICKS = ("surge", "sway", "heave", "yaw")
LIVE_STICKS = "sticks"
"""Live stream only: the four sticks as one entity (the file has one entity per stick)."""
LIVE_PITCH = "pitch"
"""Live stream only: pitch and its target as one entity."""


def _window(seconds: float = PLOT_WINDOW_S) -> rrb.VisibleTimeRange:
    return rrb.VisibleTimeRange(
        VEHICLE_TIME,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0),
    )


def _axis(seconds: float) -> rrb.TimeAxis:
    """A time axis showing the last `seconds` before the cursor: the view scrolls with it."""
    return rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0)))


def _plot(name: str, contents: list[str], seconds: float = PLOT_WINDOW_S) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, origin="/", contents=contents, time_ranges=[
        _window(seconds)], axis_x=_axis(seconds), plot_legend=_NO_LEGEND)


def scene_view(vehicle_ids: Sequence[str]) -> rrb.Spatial3DView:
    """3D view of the world (NED): every blimp's body, thrust arrows and trail, and the rings."""
    contents = [f"+ {RINGS_ROOT}/**"]
    for vid in vehicle_ids:
        contents += [f"+ {body_path(vid)}/**", f"+ {vehicle_path(vid, 'trail')}"]
    return rrb.Spatial3DView(
        name="Scene (NED)", origin="/", contents=contents,
        eye_controls=rrb.EyeControls3D(position=(-2.6, -2.6, -2.6), look_target=(0.3, 0.3, -1.0),
                                       eye_up=(0.0, 0.0, -1.0)),
    )


def attitude_view(vid: str) -> rrb.TimeSeriesView:
    return _plot(f"{vid}: attitude rad · r/p/y = red/green/blue · light = IMU",
                 [f"+ {entity_path(SIM_TRUTH, vid, 'attitude')}/**",
                  f"+ {entity_path(IMU, vid, 'attitude')}/**"])


def rates_view(vid: str) -> rrb.TimeSeriesView:
    return _plot(f"{vid}: rates rad/s · x/y/z = red/green/blue · light = IMU",
                 [f"+ {entity_path(IMU, vid, 'gyro')}/**",
                  f"+ {entity_path(SIM_TRUTH, vid, 'rate')}/**"])


def pitch_view(vid: str) -> rrb.TimeSeriesView:
    return _plot(f"{vid}: pitch, target rad · dot = window opened",
                 [f"+ {entity_path(CONTROLLER_STATUS, vid, 'pitch_rad')}",
                  f"+ {entity_path(CONTROLLER_STATUS, vid, 'pitch_target_rad')}",
                  f"+ {entity_path(CONTROLLER_STATUS, vid, LIVE_PITCH)}",
                  f"+ {entity_path(CONTROLLER_STATUS, vid, 'window_opened')}"])


def window_lane_view(vid: str) -> rrb.StateTimelineView:
    """The last few seconds of the window phase: every preemption window on its own."""
    return rrb.StateTimelineView(
        name=f"{vid}: windows, last {WINDOW_LANE_S:g} s · balancing orange, stabilising blue",
        origin="/",
        contents=[f"+ {entity_path(CONTROLLER_STATUS, vid, 'window_phase')}"],
        time_view=_axis(WINDOW_LANE_S),
    )


def session_lanes_view(vid: str) -> rrb.StateTimelineView:
    """The whole session: flight mode, failsafe and arming (and the window phase)."""
    return rrb.StateTimelineView(
        name=f"{vid}: whole session", origin="/",
        contents=[f"+ {entity_path(CONTROLLER_STATUS, vid, name)}"
                  for name in ("flight_mode", "failsafe", "arming", "window_phase")],
    )


def window_count_view(vid: str) -> rrb.TimeSeriesView:
    return _plot(f"{vid}: windows opened (count)",
                 [f"+ {entity_path(CONTROLLER_STATUS, vid, 'window_count')}"])


def sticks_view(vid: str) -> rrb.TimeSeriesView:
    return _plot(f"{vid}: sticks · surge/sway/heave red/green/blue",
                 [f"+ {entity_path(PILOT_COMMAND, vid, axis)}" for axis in STICKS]
                 + [f"+ {entity_path(PILOT_COMMAND, vid, LIVE_STICKS)}"])


def motors_view(vid: str) -> rrb.TimeSeriesView:
    return _plot(f"{vid}: motors, normalised",
                 [f"+ {MOTOR_COMMAND.key(vid)}/**",
                  f"- {entity_path(MOTOR_COMMAND, vid, 'armed')}"])


def windows_panel(vid: str) -> rrb.Container:
    # One lane above, four below (mode, failsafe, armed, window phase): shares that let all
    # four whole-session lanes show at the README picture's 1280x720.
    return rrb.Vertical(window_lane_view(vid), session_lanes_view(vid), row_shares=[1, 2.6],
                        name=f"{vid}: windows")


def vehicle_tab(vid: str) -> rrb.Container:
    return rrb.Vertical(
        rrb.Horizontal(attitude_view(vid), rates_view(vid)),
        rrb.Horizontal(pitch_view(vid), windows_panel(vid)),
        rrb.Horizontal(sticks_view(vid), motors_view(vid), window_count_view(vid),
                       column_shares=[2, 2, 1]),
        row_shares=[1, 1.6, 1], name=vid,
    )


def health_panel(vehicle_ids: Sequence[str]) -> rrb.Container:
    """Heartbeats and telemetry's own counts: a summary table, events, rates and latency."""
    summaries = [rrb.TextDocumentView(name=f"{vid}: health", origin="/",
                                      contents=[f"+ {vehicle_path(vid, 'telemetry', 'summary')}"])
                 for vid in vehicle_ids]
    events = rrb.TextLogView(
        name="events", origin="/", contents=[f"+ {vehicle_path(vid)}/**" for vid in vehicle_ids],
    )
    rates = _plot("message rates (Hz) and step latency (s)",
                  [f"+ {vehicle_path(vid, 'telemetry', 'rate_hz')}/**" for vid in vehicle_ids]
                  + [f"+ {entity_path(CONTROLLER_STATUS, vid, 'step_latency_s')}"
                     for vid in vehicle_ids], seconds=60.0)
    services = rrb.StateTimelineView(
        name="services", origin="/",
        contents=[f"+ {health_root(vid)}/**" for vid in vehicle_ids],
        time_ranges=[_window(60.0)],
    )
    return rrb.Tabs(*summaries, events, rates, services, name="health")


def dashboard_blueprint(vehicle_ids: Sequence[str]) -> rrb.Blueprint:
    """The dashboard for these vehicles (one tab each); data-independent."""
    vehicle_ids = list(dict.fromkeys(vehicle_ids))
    left = rrb.Vertical(scene_view(vehicle_ids), health_panel(vehicle_ids), row_shares=[3, 2])
    if vehicle_ids:
        tabs = [vehicle_tab(vid) for vid in vehicle_ids]
        right: rrb.Container = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs, name="vehicles")
        layout: rrb.Container = rrb.Horizontal(left, right, column_shares=[2, 3])
    else:
        layout = left
    return rrb.Blueprint(
        layout,
        rrb.TimePanel(timeline=VEHICLE_TIME, state="collapsed", play_state="following"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
    )


# --- The live stream: what a live viewer is sent (see dashboards.sinks) --------------------------

def _vehicle_routes(vid: str) -> tuple[dict[str, Route], dict[str, tuple[str, ...]], str]:
    """Routes of one vehicle's live entities, merged entities' members, and the health root."""
    routes: dict[str, Route] = {}
    members: dict[str, tuple[str, ...]] = {}

    def merge(target: str, leaves: Sequence[str]) -> None:
        members[target] = tuple(leaves)
        for i, leaf in enumerate(leaves):
            routes[leaf] = (MERGE, target, i)

    angles, rates = ("roll", "pitch", "yaw"), ("omega_x", "omega_y", "omega_z")
    for topic, group, names in ((IMU, "attitude", angles), (IMU, "gyro", rates),
                                (SIM_TRUTH, "attitude", angles), (SIM_TRUTH, "rate", rates)):
        base = entity_path(topic, vid, group)
        merge(base, [f"{base}/{n}" for n in names])
    merge(MOTOR_COMMAND.key(vid), [f"{MOTOR_COMMAND.key(vid)}/{n}" for n in MOTOR_NAMES])
    merge(entity_path(PILOT_COMMAND, vid, LIVE_STICKS),
          [entity_path(PILOT_COMMAND, vid, n) for n in STICKS])
    merge(entity_path(CONTROLLER_STATUS, vid, LIVE_PITCH),
          [entity_path(CONTROLLER_STATUS, vid, n) for n in ("pitch_rad", "pitch_target_rad")])
    for name in ("window_phase", "flight_mode", "failsafe", "arming", "window_count",
                 "window_opened", "events"):
        path = entity_path(CONTROLLER_STATUS, vid, name)
        routes[path] = (KEEP, path, 0)
    for path in (entity_path(PILOT_COMMAND, vid, "events"),
                 vehicle_path(vid, "telemetry", "summary")):
        routes[path] = (KEEP, path, 0)
    for path in (body_path(vid), vehicle_path(vid, "trail"), vehicle_path(vid, "body", "thrust")):
        routes[path] = (LATEST, path, 0)
    return routes, members, health_root(vid)


@lru_cache(maxsize=256)
def _routes_of(vid: str) -> tuple[dict[str, Route], dict[str, tuple[str, ...]], str]:
    return _vehicle_routes(vid)


def _vid_of(entity: str) -> str | None:
    parts = entity.strip("/").split("/")
    return parts[1] if len(parts) >= 3 and parts[0] == ROOT else None


def _route(entity: str) -> Route | None:
    vid = _vid_of(entity)
    if vid is None:
        return None
    routes, _, health = _routes_of(vid)
    found = routes.get(entity.strip("/"))
    if found is not None:
        return found
    # Each service's live state and its events (not its counters: the file has those).
    if entity.startswith(health + "/") and entity.rsplit("/", 1)[-1] in ("state", "events"):
        return (KEEP, entity, 0)
    return None


def _keep_static(entity: str) -> bool:
    """World frame, rings and each body's geometry: static, drawn by the 3D view."""
    path = entity.strip("/")
    if path == "" or path.startswith(WORLD_ROOT + "/"):
        return True
    vid = _vid_of(path)
    return vid is not None and path.startswith(body_path(vid) + "/")


def _members(target: str) -> tuple[str, ...]:
    vid = _vid_of(target)
    return () if vid is None else _routes_of(vid)[1].get(target.strip("/"), ())


def live_layout() -> LiveLayout:
    """What a live viewer gets: what `dashboard_blueprint` shows and no more, the series of a
    plot as one entity (a browser ingests a few dozen messages a second; each entity is one
    message per send). The recording file keeps every entity at full rate."""
    return LiveLayout(route=_route, keep_static=_keep_static, group_members=_members)
