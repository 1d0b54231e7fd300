"""The lab's synthetic pilot reaches the product only through the plugin point
(services/plugins.py): the pilot service builds it with the session's end rules, `blimp sim`
checks its argument before any child starts and has telemetry draw its ring."""

from __future__ import annotations

import json

import pytest

from lab.pilots.synthetic import SyntheticSource
from services.common.config import ConfigError
from services.pilot.inputs import Sticks
from services.pilot.service import PilotConfig, make_source
from services.plugins import pilot_inputs
from services.sim import SimConfig, child_argv, prepare_pilot
from tests.helpers.procs import REPO


def test_the_synthetic_kind_comes_from_the_plugin_point():
    assert "synthetic" in pilot_inputs()  # the lab's entry point, installed beside the product
    source = make_source(PilotConfig(input="synthetic:2", exit_when_done=True,
                                     synthetic_give_up_s=60.0))
    assert isinstance(source, SyntheticSource)
    assert source.give_up_s == 60.0
    assert source.end_after_pass_s == 2.0  # the session ends a little after the pass
    assert make_source(PilotConfig(input="synthetic:2")).end_after_pass_s is None


def test_a_synthetic_source_gives_up_at_its_time():
    source = make_source(PilotConfig(input="synthetic:1", synthetic_give_up_s=0.5))
    assert isinstance(source.poll(0.49), Sticks)
    assert source.poll(0.5) is None


def test_blimp_sim_checks_the_argument_and_draws_the_ring_for_a_ring_pilot():
    maneuvers = REPO / "deploy" / "maneuvers"
    with pytest.raises(ConfigError, match="participant must be 1..3"):
        prepare_pilot("synthetic:9", maneuvers)
    assert prepare_pilot("synthetic:2", maneuvers)[0] == "synthetic:2"
    ports = {"driver": 1, "controller": 2, "pilot": 3, "telemetry": 4}
    ringed = child_argv("telemetry", SimConfig(pilot="synthetic:1", ports=ports))
    (rings,) = [a.removeprefix("rings=") for a in ringed if a.startswith("rings=")]
    ring = PilotConfig().ring
    assert json.loads(rings) == [{"center_ned_m": list(ring.centre_ned_m),
                                  "radius_m": ring.radius_m, "normal_ned": list(ring.normal_ned)}]
    scripted = child_argv("telemetry", SimConfig(pilot="script:default", ports=ports))
    assert not any(a.startswith("rings=") for a in scripted)
