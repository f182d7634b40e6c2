"""A NAV_TAKEOFF whose answer is lost: qball-gcs resends it, and ArduCopter (qball-sitl's
ArduPilot style too) refuses the resend, already climbing ("can't takeoff again", result 4).
Seen on a loaded machine, where the first answer was lost in a full socket buffer: the vehicle
took off and connect gave up. The vehicle taking off or in the air is the answer then."""

from __future__ import annotations

import pytest

from integration.ports import free_udp_port
from integration.sitl_runner import running_sitl
from qball_gcs.io.link import Link, parse_url
from qball_gcs.io.modes import VehicleMode
from qball_gcs.io.vehicle import CommandRefused, Vehicle
from sitl.vehicle.modes import Style

NAV_TAKEOFF, FAILED = 22, 4


def _lose_the_first_answer_to(server, command: int) -> list[int]:
    """The vehicle carries the command out but its first COMMAND_ACK goes nowhere."""
    endpoint, lost = server.endpoint, []
    ack = endpoint._ack

    def lossy_ack(link, message, command_id, result):
        if command_id == command and not lost:
            lost.append(result)
            return
        ack(link, message, command_id, result)

    endpoint._ack = lossy_ack
    return lost


def test_a_resent_takeoff_refused_while_climbing_is_the_takeoff(qball):
    port = free_udp_port()
    with running_sitl(qball, [port], style=Style.ARDUPILOT, speedup=4.0) as server:
        link = Link(parse_url(f"udp:127.0.0.1:{port}"))
        vehicle = Vehicle.connect(link, 10.0)
        try:
            vehicle.request_telemetry({"EXTENDED_SYS_STATE": 5.0, "LOCAL_POSITION_NED": 10.0})
            with pytest.raises(CommandRefused) as refused:  # disarmed: refused at once
                vehicle.takeoff(0.5)
            assert (refused.value.result, refused.value.attempt) == (FAILED, 0)
            vehicle.set_mode(VehicleMode.OFFBOARD)  # GUIDED
            vehicle.arm()
            lost = _lose_the_first_answer_to(server, NAV_TAKEOFF)
            vehicle.takeoff(0.5)  # no answer, resent, refused: but it is taking off
            assert lost == [0]  # the first was accepted, and its answer lost
            vehicle.wait_for(lambda: not vehicle.on_ground, 5.0, "the vehicle in the air")
            vehicle.wait_for(lambda: vehicle.position().down_m < -0.4, 20.0, "the climb")
        finally:
            vehicle.close()
            link.close()
