"""The lab's synthetic pilot reaches the product only through the plugin point
(services/plugins.py): the pilot service builds it with the session's end rules and the kind's
own settings (its `[synthetic]` table), `blimp sim` checks its argument before any child starts
and has telemetry draw its ring."""

from __future__ import annotations

import json

import pytest

from lab.pilots.participants import DEFAULT_PARTICIPANTS
from lab.pilots.synthetic import SyntheticSource
from services.common.config import ConfigError, load_layered, parse_set
from services.pilot.inputs import Sticks
from services.pilot.service import PilotConfig, make_source
from services.plugins import pilot_inputs
from services.sim import SimConfig, child_argv, prepare_pilot
from tests.helpers.procs import REPO
from tests.pilot.pointmass import DT_S, PointMass


def test_the_synthetic_kind_comes_from_the_plugin_point():
    assert "synthetic" in pilot_inputs()  # the lab's entry point, installed beside the product
    source = make_source(PilotConfig(input="synthetic:2", exit_when_done=True,
                                     synthetic={"give_up_s": 60.0}))
    assert isinstance(source, SyntheticSource)
    assert source.give_up_s == 60.0
    assert source.end_after_pass_s == 2.0  # the session ends a little after the pass
    assert make_source(PilotConfig(input="synthetic:2")).end_after_pass_s is None


def test_a_synthetic_source_gives_up_at_its_time():
    source = make_source(PilotConfig(input="synthetic:1", synthetic={"give_up_s": 0.5}))
    assert isinstance(source.poll(0.49), Sticks)
    assert source.poll(0.5) is None


def test_blimp_sim_checks_the_argument_and_draws_the_ring_for_a_ring_pilot():
    maneuvers = REPO / "deploy" / "maneuvers"
    with pytest.raises(ConfigError,
                       match=rf"participant must be 1\.\.{len(DEFAULT_PARTICIPANTS)}$"):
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


def _trace(source: SyntheticSource, steps: int = 1500) -> list[Sticks]:
    body, out = PointMass(), []
    for k in range(steps):
        sticks = source.pilot.command(k * DT_S, body.state())
        out.append(sticks)
        body.step(sticks, DT_S)
    return out


def test_the_kinds_own_settings_come_from_set_and_from_its_config_table(tmp_path):
    from_set = load_layered(PilotConfig, None, {"input": "synthetic:2"},
                            parse_set(["synthetic.seed=7", "synthetic.give_up_s=30"]))
    table = tmp_path / "pilot.toml"
    table.write_text('input = "synthetic:2"\n[synthetic]\nseed = 7\ngive_up_s = 30\n')
    from_file = load_layered(PilotConfig, table, {})
    sources = [make_source(c) for c in (from_set, from_file, PilotConfig(input="synthetic:2"))]
    assert [s.give_up_s for s in sources] == [30.0, 30.0, 120.0]
    seeded, same, own = (_trace(s) for s in sources)
    assert seeded == same and seeded != own


@pytest.mark.parametrize("pair,message", [
    ("synthetic_seed=7", "synthetic_seed: moved to the synthetic input's own settings: "
                         "--set synthetic.seed=VALUE"),
    ("synthetic_give_up_s=5", "--set synthetic.give_up_s=VALUE"),
    ("synthetic_end_after_pass_s=1", "--set synthetic.end_after_pass_s=VALUE"),
    ("synthetic.seed=many", "synthetic.seed: Input should be a valid integer"),
    ("synthetic.give_up_s=0", "synthetic.give_up_s: Input should be greater than 0"),
    ("synthetic.nothing=1", "synthetic.nothing: Extra inputs are not permitted"),
    ("synthetic_nothing=1", "synthetic_nothing: Extra inputs are not permitted"),
])
def test_a_moved_or_bad_setting_is_one_line_naming_the_key(pair, message):
    with pytest.raises(ConfigError) as caught:
        load_layered(PilotConfig, None, {"input": "synthetic:1"}, parse_set([pair]))
    assert message in str(caught.value) and "\n" not in str(caught.value)
