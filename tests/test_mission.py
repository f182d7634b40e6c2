"""Mission files: the shipped ones load, mistakes name the file and the field."""

import pytest
from conftest import BUNDLED

from qball_gcs.config.mission import load_mission
from qball_gcs.config.vehicle import ConfigError


def test_shipped_missions_load():
    fig1a, vehicle_a = load_mission("fig1a")
    assert fig1a.limits.theta_max_deg == 10.0 and fig1a.altitude_m == 0.3
    assert fig1a.legs[0].north_m == -1.5
    assert vehicle_a.vehicle.thrust_gain_n == 120.0
    fig1b, vehicle_b = load_mission(BUNDLED / "missions" / "fig1b.toml")
    assert fig1b.limits.u_max == 0.028
    assert vehicle_b.vehicle.thrust_gain_n == pytest.approx(126.21)  # the calibrated preset


@pytest.mark.parametrize(
    "text, words",
    [
        ("legs = []\n", "legs"),
        ("altitude_m = -1\n[[legs]]\nnorth_m = 1\n", "altitude_m"),
        ("stream_rate_hz = 500\n[[legs]]\nnorth_m = 1\n", "stream_rate_hz"),
        ("[[legs]]\nnorth_m = 1\nspeed = 3\n", "legs.0.speed"),
        ("setpoint = 'velocity'\n[[legs]]\nnorth_m = 1\n", "setpoint"),
        ("vehicle = 'nope'\n[[legs]]\nnorth_m = 1\n", "nope"),
    ],
)
def test_mistakes_name_the_field(tmp_path, text, words):
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=words) as caught:
        load_mission(path)
    assert "\n" not in str(caught.value)


def test_a_misspelt_key_is_named_first_with_the_key_it_resembles(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("altitude_m = -1\n[[legs]]\nnorht_m = 1\n")
    with pytest.raises(ConfigError) as caught:
        load_mission(path)
    message = str(caught.value)
    assert message == (
        f"{path}: legs.0.norht_m: unknown key (did you mean north_m?); "
        "altitude_m: Input should be greater than 0; legs.0.north_m: Field required"
    )


def test_missing_mission():
    with pytest.raises(ConfigError, match="no such mission"):
        load_mission("no_such_mission")
