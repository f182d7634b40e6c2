"""Fig 1 and Fig 2 panels: the desired series follow the streamed trajectories, pitch in the
paper's sign, limits and events drawn, and 1 - w_i per rotor cut at the landing."""

from __future__ import annotations

import math

import pytest

from qball_gcs.core.reference import Trajectory
from qball_gcs.core.telemetry import AttitudeSample, MotorOutputSample, PositionSample
from qball_gcs.flight.record import FlightRecord
from qball_gcs.plots.figures import (
    FigureLimits,
    Marker,
    desired_series,
    effectiveness_panels,
    measured_pitch_paper_deg,
    plot_flight,
)


def test_desired_pitch_has_the_papers_sign(qball):
    # 1.5 m south (paper x = -1.5): the start accelerates towards -x, so x'' = g theta < 0:
    # nose up, which the paper's Fig 1(a) draws as a negative theta.
    south = Trajectory.between((0, 0, 0.3, 0), (-1.5, 0, 0.3, 0), 5.46)
    desired = desired_series([(10.0, south)], qball, end_s=20.0)
    assert desired.t_s[0] == pytest.approx(10.0) and desired.t_s[-1] < 20.0
    assert desired.pitch_paper_deg[0] < -9.0
    assert desired.north_m[-1] == pytest.approx(-1.5, abs=1e-3)
    assert desired.height_m[0] == pytest.approx(0.3)


def test_planned_pwm_is_the_mixer_inverted_along_the_trajectory(qball):
    south = Trajectory.between((0, 0, 0.3, 0), (-1.5, 0, 0.3, 0), 5.46)
    desired = desired_series([(0.0, south)], qball, end_s=6.0)
    hover = qball.mass_kg * qball.gravity_m_s2 / (4 * qball.thrust_gain_n)
    # rotor 1 (aft) and 2 (forward) share the pitch torque u_theta = K L (u1 - u2), from the
    # fourth derivative of x (eq 19); rotors 3 and 4 hold the hover command
    snap = south.at(0.0).snap[0]
    u_theta = qball.inertia_pitch_kg_m2 * snap / qball.gravity_m_s2
    step = u_theta / (2 * qball.thrust_gain_n * qball.arm_length_m)
    assert desired.pwm[0] == pytest.approx((hover + step, hover - step, hover, hover))
    assert desired.pwm[-1] == pytest.approx((hover,) * 4, abs=1e-5)  # settled
    # re-planned after rotor 2 lost 40 %: it must be commanded 1 / 0.6 times as much
    damaged = desired_series([(0.0, south)], qball, end_s=6.0, losses=[(3.0, (0, 0.4, 0, 0))])
    assert damaged.pwm[0] == pytest.approx(desired.pwm[0])
    assert damaged.pwm[-1] == pytest.approx((hover, hover / 0.6, hover, hover), abs=1e-5)


def test_measured_pitch_is_converted_to_the_papers_sign():
    assert measured_pitch_paper_deg(math.radians(10.0)) == pytest.approx(-10.0)  # nose up


def test_segments_hand_over_at_the_next_start(qball):
    first = Trajectory.between((0, 0, 0, 0), (0, 0, 0.3, 0), 1.2)
    second = Trajectory.between((0, 0, 0.3, 0), (-1.5, 0, 0.3, 0), 5.46)
    desired = desired_series([(0.0, first), (4.0, second)], qball, end_s=12.0)
    before = desired.t_s < 4.0
    assert desired.north_m[before] == pytest.approx(0.0)
    assert desired.height_m[before][-1] == pytest.approx(0.3, abs=1e-3)
    assert desired.north_m[-1] < -1.4


def test_plot_writes_a_png(qball, tmp_path):
    record = FlightRecord()
    trajectory = Trajectory.between((0, 0, 0.3, 0), (-1.5, 0, 0.3, 0), 5.46)
    record.segments.append((0.0, trajectory))
    record.landing_at_s = 8.0
    for i in range(400):
        t = i * 0.02
        s = trajectory.at(t)
        record.positions.append(PositionSample(t, s.position[0], 0, -0.3, 0, 0, 0))
        record.attitudes.append(AttitudeSample(t, 0, -s.acceleration[0] / 9.81, 0, 0, 0, 0))
        record.motors.append(MotorOutputSample(t, (1572.0, 1572.0, 1572.0, 1572.0)))
    path = plot_flight(record, qball, tmp_path / "f.png", title="t",
                       limits=FigureLimits(10.0, 0.05), markers=[Marker(2.0, "fault")],
                       peak_note="planned 10 deg", window_s=(-1.0, 8.0))  # fmt: skip
    assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 10_000
    assert math.isclose(qball.us_to_pwm(qball.pwm_to_us(0.0286)), 0.0286)


def test_effectiveness_panels_one_per_rotor_cut_at_landing(qball, tmp_path):
    import numpy as np
    from matplotlib.figure import Figure

    from qball_gcs.core.fdd.pipeline import EstimateTrace

    t = np.linspace(0.0, 10.0, 101)
    w = np.zeros((101, 4))
    w[t > 3.5, 1] = 0.4
    w[t > 8.0, 1] = 0.0  # the estimator restarts from its prior after landing at 8 s
    panels = effectiveness_panels(EstimateTrace(t, w, np.full((101, 4), 0.01)), end_s=8.0)
    assert len(panels) == 4
    ax = Figure().subplots()
    panels[1](ax)
    rotor2 = ax.get_lines()[0].get_ydata()
    assert rotor2[0] == 1.0 and rotor2[-1] == pytest.approx(0.6)  # no snap back to 1
    isolated = effectiveness_panels(EstimateTrace(t, w, np.full((101, 4), 0.01)), end_s=8.0,
                                    isolated=(2, 3.56))  # fmt: skip
    notes = []
    for panel in isolated:
        ax = Figure().subplots()
        panel(ax)
        notes.append([text.get_text() for text in ax.texts])
    assert notes[1] == [] and all("alarm on rotor 2 is taken as the one fault" in n[0]
                                  for n in (notes[0], notes[2], notes[3]))  # fmt: skip
    record = FlightRecord()
    record.segments.append((0.0, Trajectory.between((0, 0, 0.3, 0), (-1.5, 0, 0.3, 0), 5.46)))
    path = plot_flight(record, qball, tmp_path / "f2.png", extra_panels=panels)
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_demo_title_markers_and_peak_note():
    from qball_gcs.cli.demo import figure_markers, figure_title, peak_note
    from qball_gcs.config.mission import load_mission
    from qball_gcs.flight.machine import LegReport

    mission, _ = load_mission("fig2")
    leg = LegReport((0, 0, 0.3, 0), 5.46, "pitch", peak_pitch_deg=10.27, started_at_s=28.0,
                    planned_peak_pitch_deg=10.0)  # fmt: skip
    history = [
        {"event": "fault_detected", "t_vehicle_s": 31.56, "rotor": 2},
        {"event": "fault_identified", "t_vehicle_s": 32.7, "rotor": 2, "w": 0.395},
        {"event": "replanned", "t_vehicle_s": 36.6, "settling_time_s": 1.88, "binding": "rotor2",
         "healthy_settling_time_s": 1.83},
    ]  # fmt: skip
    title = figure_title(mission, [leg], history)
    assert "1 leg at 0.3 m above home" in title and "leg(s)" not in title
    assert "re-planned t_s = 1.88 s" in title and "healthy would be 1.83 s" in title
    labels = [m.label for m in figure_markers(history, (2, 0.4, 31.5))]
    assert labels == ["rotor 2 loses 40%", "detected rotor 2", "w2 = 0.40", "re-planned"]
    assert peak_note(leg) == "peak |pitch|: planned 10.00 deg, flown 10.27 deg"
