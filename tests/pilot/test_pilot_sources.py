"""What each pilot source can do beyond `PilotSource`, as the pilot service asks it: the synthetic
pilot sees the vehicle and flies through a ring, the keyboard shows the controller's status, a
script does neither; the session's one-line summary follows from it."""

from __future__ import annotations

from lab.pilots.synthetic_source import make_synthetic_source
from services.pilot.inputs import FliesThroughARing, PilotSource, SeesTheVehicle, ShowsStatus
from services.pilot.keyboard import KeyboardSource
from services.pilot.script import ScriptSource, parse_maneuver
from services.pilot.service import PilotConfig, task_summary


def test_synthetic_pilot_sees_the_vehicle_and_reports_its_ring_pass():
    source = make_synthetic_source("1", PilotConfig())
    assert isinstance(source, PilotSource)
    assert isinstance(source, SeesTheVehicle) and isinstance(source, FliesThroughARing)
    assert not isinstance(source, ShowsStatus)
    assert task_summary(source, 30.0) == "ring not passed; gave up at t=30.0 s"
    source.pilot.passed_t_s = 12.34  # what the pilot sets when it sees itself through the ring
    assert source.passed_t_s == 12.34
    assert task_summary(source, 30.0) == "ring passed at t=12.3 s"


def test_keyboard_shows_status_and_a_script_does_nothing_more():
    assert issubclass(KeyboardSource, ShowsStatus)
    assert not issubclass(KeyboardSource, SeesTheVehicle)
    script = ScriptSource(parse_maneuver("0 neutral\n1 end\n"))
    assert not isinstance(script, SeesTheVehicle | ShowsStatus | FliesThroughARing)
    assert task_summary(script, 1.0) == "script ended at t=1.0 s"
