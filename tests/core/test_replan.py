"""The re-planning policy: hold on detection (continuous, nearly still), re-plan on
identification (never faster than healthy), return or land with the reason when it must."""

import pytest

from qball_gcs.core.fault import FaultDetected, FaultIdentified
from qball_gcs.core.params import PlanningLimits
from qball_gcs.core.planner import leg_peaks, plan_leg
from qball_gcs.core.replan import (
    Decision,
    DecisionAction,
    FaultResponse,
    HoldAction,
    Phase,
    ReplanSettings,
    decide,
)

LIMITS = PlanningLimits(theta_max_deg=10.0, u_max=0.05)
POSE = (-0.6, 0.0, 0.3, 0.0)
RATE = (-0.25, 0.0, 0.0, 0.0)
TARGET = (-1.5, 0.0, 0.3, 0.0)


def test_detection_holds_nearly_still_from_the_current_position(qball):
    response = FaultResponse(qball, LIMITS)
    action = response.on_event(FaultDetected(2, 31.6), POSE, RATE, TARGET)
    assert isinstance(action, HoldAction) and action.rotor == 2
    start = action.trajectory.at(0.0)
    assert start.position == pytest.approx(POSE) and start.velocity == pytest.approx((0,) * 4)
    assert action.trajectory.settling_time_s == 900.0
    assert leg_peaks(qball, action.trajectory).pitch_deg < 0.01
    # 30 s into the hold (the paper's Fig 2) it has moved 1.6 % of the way
    moved = action.trajectory.at(30.0).position[0] - POSE[0]
    assert moved == pytest.approx(0.016 * (TARGET[0] - POSE[0]), rel=0.05)
    assert response.phase is Phase.HOLDING
    assert response.on_event(FaultDetected(2, 31.7), POSE, RATE, TARGET) is None  # again: no news


def test_identification_replans_no_faster_than_healthy(qball):
    response = FaultResponse(qball, LIMITS)
    response.on_event(FaultDetected(2, 31.6), POSE, RATE, TARGET)
    still = (0.0, 0.0, 0.0, 0.0)
    action = response.on_event(FaultIdentified(2, 0.4, 0.01, 33.0), POSE, still, TARGET)
    assert isinstance(action, DecisionAction) and action.decision is Decision.CONTINUE
    assert action.loss == (0.0, 0.4, 0.0, 0.0)
    healthy = plan_leg(qball, LIMITS, POSE, TARGET)
    assert action.plan.settling_time_s >= healthy.settling_time_s
    assert action.plan.peaks.pwm[1] <= 0.05 * (1 + 1e-9)
    assert "rotor 2 at 60%" in action.reason
    assert response.phase is Phase.DECIDED


def test_complete_loss_lands_with_the_reason(qball):
    action = decide(qball, LIMITS, POSE, RATE, TARGET, (0.0, 1.0, 0.0, 0.0), ReplanSettings())
    assert action.decision is Decision.LAND and action.plan is None
    assert "no settling time can meet the limits" in action.reason


def test_partial_loss_beyond_hover_margin_lands(qball):
    # rotor 2 keeps 50 %: it would need 0.057 PWM to hover, above u_max = 0.05
    action = decide(qball, LIMITS, POSE, RATE, TARGET, (0.0, 0.5, 0.0, 0.0), ReplanSettings())
    assert action.decision is Decision.LAND and "hover PWM of rotor 2" in action.reason


def test_return_home_when_the_target_takes_too_long(qball):
    settings = ReplanSettings(on_infeasible=Decision.RETURN, max_settling_s=8.0)
    far, home = (-20.0, 0.0, 0.3, 0.0), (0.0, 0.0, 0.3, 0.0)
    pose = (-1.0, 0.0, 0.3, 0.0)
    action = decide(qball, LIMITS, pose, (0,) * 4, far, (0, 0.4, 0, 0), settings, home=home)
    assert action.decision is Decision.RETURN
    assert action.plan.trajectory.target == home
    assert "more than the 8 s allowed" in action.reason
    landing = decide(qball, LIMITS, pose, (0,) * 4, far, (0, 0.4, 0, 0), settings, home=None)
    assert landing.decision is Decision.LAND


def test_a_second_rotor_alarm_while_holding_lands_at_once(qball):
    response = FaultResponse(qball, LIMITS)
    response.on_event(FaultDetected(2, 29.0), POSE, RATE, TARGET)
    assert response.on_event(FaultIdentified(1, 0.44, 0.02, 29.5), POSE, RATE, TARGET) is None
    action = response.on_event(FaultDetected(1, 29.1), POSE, RATE, TARGET)
    assert action.decision is Decision.LAND and action.plan is None
    assert "rotors 2 and 1" in action.reason
    assert response.on_event(FaultIdentified(2, 0.4, 0.02, 30.0), POSE, RATE, TARGET) is None
