"""The per-link ingress limits of the vehicle services' sessions (zenoh's downsampling)."""

from __future__ import annotations

import json

from services.cli.common import INGRESS_LIMIT_HZ, with_ingress_limits
from services.common.zenoh_config import ZenohSettings, build_config


def downsampling(name: str, settings: ZenohSettings) -> list[dict]:
    return json.loads(build_config(with_ingress_limits(name, settings)).get_json("downsampling"))


def test_the_controllers_inputs_are_limited_per_link_on_ingress():
    [item] = downsampling("controller", ZenohSettings())
    assert item["flows"] == ["ingress"] and item["messages"] == ["put"]
    assert {r["key_expr"]: r["freq"] for r in item["rules"]} == {
        "blimp/*/pilot/command": INGRESS_LIMIT_HZ, "blimp/*/imu": INGRESS_LIMIT_HZ}


def test_the_driver_is_limited_other_services_are_not():
    assert [r["key_expr"] for r in downsampling("driver", ZenohSettings())[0]["rules"]] == [
        "blimp/*/motors/command"]
    assert downsampling("router", ZenohSettings(mode="router")) == []
    assert downsampling("telemetry", ZenohSettings()) == []
    assert downsampling("pilot", ZenohSettings()) == []


def test_no_limit_behind_a_router_where_every_publisher_shares_one_link():
    client = ZenohSettings(mode="client", connect=("tcp/127.0.0.1:7447",))
    assert downsampling("controller", client) == []
