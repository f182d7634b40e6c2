"""MAVSDK-Python 4 (native API) flies the SITL: connect, steady health, arm, offboard position
1.5 m north and 0.3 m up, arrive within 0.1 m, hold, land, disarm."""

from __future__ import annotations

import asyncio
import math
import time

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.failure import FailureAsync, FailureType, FailureUnit
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

from integration.ports import free_udp_port
from integration.sitl_runner import running_sitl

TARGET_NED = (1.5, 0.0, -0.3)
SPEEDUP = 4.0


def _healthy(health) -> bool:
    return all(
        (
            health.is_gyrometer_calibration_ok,
            health.is_accelerometer_calibration_ok,
            health.is_magnetometer_calibration_ok,
            health.is_local_position_ok,
            health.is_home_position_ok,
            health.is_armable,
        )
    )


async def _wait(predicate, timeout_s: float, what: str, period_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = await predicate()
        if value:
            return value
        await asyncio.sleep(period_s)
    raise AssertionError(f"timed out waiting for {what}")


async def _fly(port: int, server) -> dict:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK found no autopilot"
        telemetry, action, offboard = (
            TelemetryAsync(system),
            ActionAsync(system),
            OffboardAsync(system),
        )

        async def healthy():
            return _healthy(await telemetry.health())

        await _wait(healthy, 10.0, "health ok")
        samples = []
        for _ in range(20):  # 1 s of wall time = 4 s simulated: health must not flicker
            samples.append(_healthy(await telemetry.health()))
            await asyncio.sleep(0.05)
        assert all(samples), f"health flickered: {samples}"

        await action.arm()
        await _wait(telemetry.armed, 5.0, "armed")
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, TARGET_NED[2], 0.0))
        await offboard.start()
        await offboard.set_position_ned(PositionNedYaw(*TARGET_NED, 0.0))

        async def error_m():
            pv = await telemetry.position_velocity_ned()
            p = pv.position
            return math.dist((p.north_m, p.east_m, p.down_m), TARGET_NED)

        async def arrived():
            return await error_m() < 0.1

        await _wait(arrived, 30.0, "arrival within 0.1 m")
        t_arrived = server.sim.t_s
        hold_errors = []
        while server.sim.t_s < t_arrived + 3.0:  # hold 3 s simulated
            hold_errors.append(await error_m())
            await asyncio.sleep(0.05)
        mode_during_hold = await telemetry.flight_mode()

        await action.land()

        async def disarmed():
            return not await telemetry.armed()

        await _wait(disarmed, 30.0, "disarm after landing")

        # MAVSDK's Failure plugin, gated by SYS_FAILURE_EN (a PX4 int parameter, bytewise)
        param = ParamAsync(system)
        assert await param.get_param_int("SYS_FAILURE_EN") == 0
        await param.set_param_int("SYS_FAILURE_EN", 1)
        await FailureAsync(system).inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 3)
        loss_after_inject = server.sim.rotor_loss
        return {"hold_errors": hold_errors, "mode": mode_during_hold, "loss": loss_after_inject}


def test_mavsdk_offboard_flight(qball):
    port = free_udp_port()
    with running_sitl(qball, [port], speedup=SPEEDUP) as server:
        result = asyncio.run(asyncio.wait_for(_fly(port, server), timeout=90))
        truth = server.sim.sensors().position_ned_m
        events = [e["event"] for e in server.events_seen]
    assert result["mode"] == FlightMode.OFFBOARD
    assert max(result["hold_errors"]) < 0.1
    assert abs(truth[0] - TARGET_NED[0]) < 0.15 and abs(truth[2]) < 0.05  # landed below target
    assert events.count("armed") == 2  # armed, then disarmed on touchdown
    assert result["loss"] == (0.0, 0.0, 1.0, 0.0)
