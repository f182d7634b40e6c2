"""Fly the paper's Fig 2 mission with a rotor fault, in lockstep, and print what happened.

    python examples/fault_in_lockstep.py [ONSET_S]

The whole mission (take-off, the leg, landing) runs in this process with the same flight state
machine and fault pipeline as `qball-gcs connect`, on the simulated Qball-X4: rotor 2 loses 40 %
of its effectiveness at ONSET_S of vehicle time (default 31.5 s, as in the paper); the vehicle
holds, the loss is identified, and the rest of the leg is re-planned within what is left.
"""

import sys

from qball_gcs import load_mission
from sitl import ScheduledFault, fly_mission

SHOWN = ("leg_started", "fault_detected", "hold_started", "fault_identified", "decision",
         "replanned", "leg_done", "landed")  # fmt: skip


def main() -> None:
    onset_s = float(sys.argv[1]) if len(sys.argv) > 1 else 31.5
    mission, config = load_mission("fig2")  # a bundled mission, or a TOML / .plan path
    result = fly_mission(mission, config, faults=[ScheduledFault(onset_s, rotor=2, w=0.4)])
    for event in result.events:
        if event["event"] in SHOWN:
            details = {k: v for k, v in event.items() if k not in ("event", "t_vehicle_s")}
            print(f"{event['t_vehicle_s']:8.2f} s  {event['event']:<17} {details}")
    print(f"outcome: {result.outcome.value}")


if __name__ == "__main__":
    main()
