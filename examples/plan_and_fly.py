"""Plan the paper's Fig 1(a) leg in closed form and fly it on the simulated Qball-X4.

    python examples/plan_and_fly.py

1.5 m forward at 0.3 m under a 10 deg pitch limit: the shortest settling time of the paper's
critically damped reference (5.46 s), the limit that binds, and the leg flown in this process on
the same plant and onboard controller as `qball-sitl` (lockstep, no sockets).
"""

from qball_gcs import PlanningLimits, load_vehicle_config, plan_leg
from sitl import simulate


def main() -> None:
    config = load_vehicle_config("qball_x4")  # a bundled preset (`qball-gcs presets`), or a path
    limits = PlanningLimits(theta_max_deg=10.0)
    # Poses are (x, y, z, yaw) in the paper's frame: x forward, y left, z up [m, rad].
    start, target = (0.0, 0.0, 0.3, 0.0), (-1.5, 0.0, 0.3, 0.0)
    plan = plan_leg(config.vehicle, limits, start=start, target=target)
    print(f"settling time {plan.settling_time_s:.4f} s, binding limit {plan.binding.limit}")
    print(f"planned peak pitch {plan.peaks.pitch_deg:.2f} deg")

    trace = simulate(plan.trajectory, config.vehicle)  # hover 1 s, fly the leg, hold 2 s
    print(f"flown: arrived within {trace.final_error_m() * 1000:.1f} mm, "
          f"peak pitch {abs(trace.pitch_paper_deg).max():.1f} deg")


if __name__ == "__main__":
    main()
