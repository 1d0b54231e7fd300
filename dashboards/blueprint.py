"""Dashboard blueprints: the viewer layout as a function of the vehicle ids only, never of data.

Layout: the 3D scene (blimps, trails, rings) and a health panel on the left; one tab per vehicle
on the right with attitude, body rates, pitch against its target, the window-phase lanes (with
mode, failsafe and arming), sticks and motors. Entity paths are those of `dashboards.entities`.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from dashboards.entities import (
    RINGS_ROOT,
    VEHICLE_TIME,
    body_path,
    entity_path,
    vehicle_path,
)
from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    SIM_TRUTH,
)

PLOT_WINDOW_S = 20.0
"""Time-series views show the last this-many seconds before the time cursor."""


def _window(seconds: float = PLOT_WINDOW_S) -> rrb.VisibleTimeRange:
    return rrb.VisibleTimeRange(
        VEHICLE_TIME,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0),
    )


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
    return rrb.TimeSeriesView(
        name=f"{vid}: attitude (rad)", origin="/",
        contents=[f"+ {entity_path(SIM_TRUTH, vid, 'attitude')}/**",
                  f"+ {entity_path(IMU, vid, 'attitude')}/**"],
        time_ranges=[_window()],
    )


def rates_view(vid: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        name=f"{vid}: body rates omega_x/y/z (rad/s)", origin="/",
        contents=[f"+ {entity_path(IMU, vid, 'gyro')}/**"], time_ranges=[_window()],
    )


def pitch_view(vid: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        name=f"{vid}: pitch vs target (rad)", origin="/",
        contents=[f"+ {entity_path(CONTROLLER_STATUS, vid, 'pitch_rad')}",
                  f"+ {entity_path(CONTROLLER_STATUS, vid, 'pitch_target_rad')}"],
        time_ranges=[_window()],
    )


def phase_view(vid: str) -> rrb.StateTimelineView:
    """Window phase lanes, with mode, failsafe and arming beneath."""
    return rrb.StateTimelineView(
        name=f"{vid}: window phase / mode / failsafe", origin="/",
        contents=[f"+ {entity_path(CONTROLLER_STATUS, vid, name)}"
                  for name in ("window_phase", "mode", "failsafe", "armed")],
        time_ranges=[_window()],
    )


def sticks_view(vid: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        name=f"{vid}: sticks", origin="/",
        contents=[f"+ {entity_path(PILOT_COMMAND, vid, axis)}"
                  for axis in ("surge", "sway", "heave", "yaw")],
        time_ranges=[_window()],
    )


def motors_view(vid: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        name=f"{vid}: motors (normalised)", origin="/",
        contents=[f"+ {MOTOR_COMMAND.key(vid)}/**",
                  f"- {entity_path(MOTOR_COMMAND, vid, 'armed')}"],
        time_ranges=[_window()],
    )


def vehicle_tab(vid: str) -> rrb.Container:
    return rrb.Grid(
        attitude_view(vid), rates_view(vid), pitch_view(vid), phase_view(vid), sticks_view(vid),
        motors_view(vid), grid_columns=2, name=vid,
    )


def _health_root(vid: str) -> str:
    """`blimp/<id>/health`: the parent of every service's heartbeat entities."""
    return HEARTBEAT.key(vid, service="").rstrip("/")


def health_panel(vehicle_ids: Sequence[str]) -> rrb.Container:
    """Heartbeats and telemetry's own counts: a summary table, events, rates and latency."""
    summaries = [rrb.TextDocumentView(name=f"{vid}: health", origin="/",
                                      contents=[f"+ {vehicle_path(vid, 'telemetry', 'summary')}"])
                 for vid in vehicle_ids]
    events = rrb.TextLogView(
        name="events", origin="/", contents=[f"+ {vehicle_path(vid)}/**" for vid in vehicle_ids],
    )
    rates = rrb.TimeSeriesView(
        name="message rates (Hz) and step latency (s)", origin="/",
        contents=[f"+ {vehicle_path(vid, 'telemetry', 'rate_hz')}/**" for vid in vehicle_ids]
        + [f"+ {entity_path(CONTROLLER_STATUS, vid, 'step_latency_s')}" for vid in vehicle_ids],
        time_ranges=[_window(60.0)],
    )
    services = rrb.StateTimelineView(
        name="services", origin="/",
        contents=[f"+ {_health_root(vid)}/**" for vid in vehicle_ids],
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
