"""A campaign flight's plant, faults and noise, as its draw says."""

from __future__ import annotations

import pytest
from campaign_specs import TINY, write_spec

from qball_gcs.campaign import warm_up as warm_up_module
from qball_gcs.campaign.draw import MISMATCHED, draw_flight
from qball_gcs.campaign.flight import build, run_flight, warm_up
from qball_gcs.campaign.spec import load_spec
from qball_gcs.campaign.warm_up import WarmUp
from sitl.plant.sensors import SensorNoise

MISMATCH = TINY + "[disturbances]\nparameter_mismatch_pct = 10\nsensor_noise_scale = [2, 3]\n"


def test_mismatch_noise_and_fault_reach_the_flight(tmp_path):
    spec = load_spec(write_spec(tmp_path, MISMATCH)).spec
    seed = next(s for s in range(10, 40) if draw_flight(spec, s).fault is not None)
    draw = draw_flight(spec, seed)
    mission, estimator, plant, faults, noise = build(spec, None, draw)
    for name in MISMATCHED:
        factor = getattr(plant.vehicle, name) / getattr(estimator.vehicle, name)
        assert factor == pytest.approx(draw.mismatch[name]) and 0.9 <= factor <= 1.1
    assert len({round(f, 6) for f in draw.mismatch.values()}) == len(MISMATCHED)
    v = plant.vehicle  # derived values follow the perturbed parameters, not the estimator's
    assert v.hover_pwm == pytest.approx(v.mass_kg * v.gravity_m_s2 / (4 * v.thrust_gain_n))
    assert v.hover_pwm != pytest.approx(estimator.vehicle.hover_pwm)
    assert 2 <= draw.noise_scale <= 3
    assert noise.gyro_rad_s == pytest.approx(SensorNoise().gyro_rad_s * draw.noise_scale)
    (fault,) = faults
    assert (fault.rotor, fault.w, fault.t_s) == draw.fault
    assert len(mission.legs) == 1 and mission.limits.phi_max_deg == 10.0


def test_wind_and_turbulence_reach_the_plant(tmp_path):
    windy = TINY + '[disturbances]\nturbulence = "light"\nwind_m_s = [0.5, 1.0]\n'
    spec = load_spec(write_spec(tmp_path, windy)).spec
    draw = draw_flight(spec, 12)
    _, estimator, plant, _, _ = build(spec, None, draw)
    wind = plant.plant.wind
    assert 0.5 <= wind.speed_m_s == draw.wind_m_s <= 1.0 and wind.from_deg == draw.wind_from_deg
    assert wind.turbulence_w20_m_s == pytest.approx(7.72) and not estimator.plant.wind.enabled
    calm = load_spec(write_spec(tmp_path, TINY, "calm.toml")).spec
    flown, still = run_flight(spec, None, 12), run_flight(calm, None, 12)
    assert flown["ok"] and flown["draw"]["wind_m_s"] == draw.wind_m_s
    assert flown["leg_errors_m"] != still["leg_errors_m"]  # the wind moved the vehicle


@pytest.mark.parametrize("name", ["smoke", "qualification"])
def test_a_worker_warms_up_on_the_bundled_specs(name):
    """The Dask workers' head start (campaign.warm_up) loads the plant and filter of each
    bundled spec: it runs through, and a flight after it is the same as without it."""
    spec = load_spec(name).spec
    seed = spec.seeds(1)[0]
    before = run_flight(spec, None, seed)
    warm_up(spec, None)  # itself, not the plugin: that one swallows errors for the flights
    again = run_flight(spec, None, seed)
    assert {k: v for k, v in before.items() if k not in ("wall_s", "cpu_s")} == {
        k: v for k, v in again.items() if k not in ("wall_s", "cpu_s")
    }


def test_a_warm_up_that_fails_is_left_to_the_flights(monkeypatch):
    def broken(spec, base):
        raise FileNotFoundError("no such mission")

    monkeypatch.setattr(warm_up_module, "warm_up", broken)
    WarmUp(load_spec("smoke").spec, None).setup(worker=None)  # no exception
