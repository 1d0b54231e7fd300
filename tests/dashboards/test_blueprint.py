"""Blueprints depend on the vehicle ids only, and name the entities the logging map writes."""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

from dashboards.blueprint import (
    WINDOW_LANE_S,
    dashboard_blueprint,
    session_lanes_view,
    vehicle_tab,
    window_lane_view,
)
from dashboards.entities import entity_path
from schemas.topics import CONTROLLER_STATUS


def test_blueprints_build_for_none_one_and_several_vehicles(tmp_path):
    for ids in ([], ["b1"], ["b1", "b2", "b3"]):
        blueprint = dashboard_blueprint(ids)
        assert isinstance(blueprint, rrb.Blueprint)
        rec = rr.RecordingStream("blimp-test")
        rec.set_sinks(rr.FileSink(str(tmp_path / f"bp{len(ids)}.rrd")))
        rec.send_blueprint(blueprint)
        rec.disconnect()


def _shape(part: object) -> object:
    """Layout without the random ids: (kind, name, origin, contents) recursively."""
    contents = getattr(part, "contents", None)
    if isinstance(part, rrb.View):
        return (part.class_identifier, part.name, part.origin, contents)
    return (type(part).__name__, getattr(part, "name", None), [_shape(c) for c in contents or []])


def test_the_same_ids_give_the_same_layout():
    assert _shape(vehicle_tab("b1")) == _shape(vehicle_tab("b1"))
    assert _shape(vehicle_tab("b1")) != _shape(vehicle_tab("b2"))


def test_a_close_up_window_lane_sits_beside_the_whole_session_lanes():
    lane = window_lane_view("b1")
    assert isinstance(lane, rrb.StateTimelineView)
    assert lane.contents == [f"+ {entity_path(CONTROLLER_STATUS, 'b1', 'window_phase')}"]
    assert f"last {WINDOW_LANE_S:g} s" in lane.name
    session = session_lanes_view("b1")
    for name in ("flight_mode", "failsafe", "arming", "window_phase"):
        assert f"+ {entity_path(CONTROLLER_STATUS, 'b1', name)}" in session.contents
