"""Campaign specs: the bundled ones load and name real files; a bad spec is one line, exit 2;
draws are a function of the seed alone."""

from __future__ import annotations

import pytest
from campaign_specs import TINY, write_spec

from qball_gcs.campaign.draw import draw_flight
from qball_gcs.campaign.flight import check_spec
from qball_gcs.campaign.spec import load_spec
from qball_gcs.cli.main import main
from qball_gcs.config.bundled import campaign_names


@pytest.mark.parametrize("name", ["smoke", "qualification"])
def test_bundled_specs_load_and_name_real_files(name):
    assert name in campaign_names()
    loaded = load_spec(name)
    check_spec(loaded.spec, None)
    assert loaded.spec.name == name


def test_smoke_is_small():
    assert load_spec("smoke").spec.flights <= 20


BAD = {
    "no such spec": (None, "no such campaign spec"),
    "not toml": ("flights = = 3", "not valid TOML"),
    "no flights": (TINY.replace("flights = 4\n", ""), "flights: Field required"),
    "unknown field": (TINY.replace("seed = 10", "seed = 10\nspeed = 3"),
                      "speed: unknown key (did you mean seed?)"),  # fmt: skip
    "reversed range": (TINY.replace("[0.3, 0.45]", "[0.45, 0.3]"), "high end below its low end"),
    "w above 1": (TINY.replace("[0.3, 0.45]", "[0.3, 1.5]"), "within [0, 1]"),
    "rotor 5": (TINY.replace("w = [0.3", "rotors = [5]\nw = [0.3"), "rotors are 1..4"),
    "files and random": (TINY.replace("[mission]\n", '[mission]\nfiles = ["fig2"]\n'),
                         "either files"),  # fmt: skip
    "bad mission field": (TINY.replace("settle_s = 0.5", "settle_s = -1"), "settle_s"),
    "no such preset": (TINY.replace('"paper_fig1"', '"nope"'), "no such config file"),
    "no such mission": (TINY.replace("[mission.random]\nlegs = 1\ndistance_m = [0.5, 0.8]\n",
                                     "").replace("[mission]\n", '[mission]\nfiles = ["nope"]\n')
                        .replace("altitude_m = 0.3\nsettle_s = 0.5\nfirst_leg_at_s = 4.0\n", "")
                        .split("[mission.limits]")[0] + "[faults]" + TINY.split("[faults]")[1],
                        "no such mission"),  # fmt: skip
    "gale": (TINY + "[disturbances]\nwind_m_s = [0, 40]\n", "up to 30 m/s"),
    "turbulence": (TINY + "[disturbances]\nturbulence = \"stormy\"\n", "light, moderate"),
    "mismatch on generic_x": (TINY.replace('estimator = "paper_fig1"', 'estimator = "paper_fig1"'
                                           '\nplant = "generic_x_sim"')
                              + "[disturbances]\nparameter_mismatch_pct = 5\n", "own physics"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_spec_is_one_line_and_exit_2(case, tmp_path, capsys):
    text, expected = BAD[case]
    spec = "nope.toml" if text is None else str(write_spec(tmp_path, text))
    code = main(["campaign", spec, "--out", str(tmp_path / "out"), "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("qball-gcs campaign: error: ")
    assert expected in err and "Traceback" not in err


def test_bad_options_exit_2(tmp_path, capsys):
    spec = str(write_spec(tmp_path))
    for argv in (["--flights", "0"], ["--workers", "x"], ["--scheduler", "localhost"]):
        with pytest.raises(SystemExit) as stop:
            main(["campaign", spec, *argv])
        assert stop.value.code == 2
    code = main(["campaign", spec, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert code == 2 and "--workers" in capsys.readouterr().err


def test_draws_depend_on_the_seed_alone(tmp_path):
    spec = load_spec(write_spec(tmp_path)).spec
    assert draw_flight(spec, 11) == draw_flight(spec, 11)
    draws = [draw_flight(spec, seed) for seed in range(200)]
    faults = [d.fault for d in draws if d.fault is not None]
    assert 0.6 < len(faults) / len(draws) < 0.9  # probability 0.75
    assert {f[0] for f in faults} == {1, 2, 3, 4}
    assert all(0.3 <= f[1] <= 0.45 and 4.3 <= f[2] <= 5.0 for f in faults)
    distances = [(d.legs[0][0] ** 2 + d.legs[0][1] ** 2) ** 0.5 for d in draws]
    assert min(distances) >= 0.5 - 1e-3 and max(distances) <= 0.8 + 1e-3
