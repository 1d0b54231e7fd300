"""deploy/vehicles/gt-mab.toml is the default VehicleParams; bad files fail with one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.common.vehicle import VehicleParams, VehicleParamsError, load_vehicle_params

GT_MAB = Path(__file__).resolve().parents[2] / "deploy" / "vehicles" / "gt-mab.toml"


def test_default_vehicle_file_equals_the_defaults() -> None:
    assert load_vehicle_params(GT_MAB) == VehicleParams()


def test_default_vehicle_file_sets_every_field() -> None:
    import tomllib

    # [hardware] is the gondola's wiring (services/driver/hardware/config.py), not the model's
    keys = set(tomllib.loads(GT_MAB.read_text())) - {"hardware"}
    assert keys == set(VehicleParams.model_fields)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (('mass_kg = 0.1249', 'mass_kg = "heavy"'), "mass_kg"),
        (('r1_m = 0.09705', 'r1_m = 0.09705\nwingspan_m = 1.0'), "wingspan_m"),
        (('mass_kg = 0.1249', 'mass_kg = -0.1249'), "mass_kg"),
        (('added_mass_kg = [0.0466, 0.0466, 0.0545]', 'added_mass_kg = [0.0466]'),
         "added_mass_kg"),
    ],
)
def test_bad_vehicle_file_gives_a_one_line_error(
    tmp_path: Path, change: tuple[str, str], field: str
) -> None:
    text = GT_MAB.read_text()
    assert change[0] in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(change[0], change[1], 1))
    with pytest.raises(VehicleParamsError) as info:
        load_vehicle_params(bad)
    message = str(info.value)
    assert "\n" not in message
    assert field in message and str(bad) in message


def test_unreadable_and_invalid_toml(tmp_path: Path) -> None:
    with pytest.raises(VehicleParamsError, match="cannot read"):
        load_vehicle_params(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("mass_kg = = 1\n")
    with pytest.raises(VehicleParamsError, match="not valid TOML"):
        load_vehicle_params(broken)
