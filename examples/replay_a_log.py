"""Run the fault pipeline over a flight log, as `qball-gcs replay LOG --config PRESET` does.

    python examples/replay_a_log.py [LOG] [PRESET]

Without a LOG, a 40 s flight of the simulated Qball-X4 is recorded to a temporary tlog first
(rotor 3 loses 30 % at 25 s), so the example runs anywhere. With one, give the preset or config
file that fits the vehicle (`qball-gcs identify LOG --out my_quad.toml` makes one).
"""

import sys
import tempfile
from pathlib import Path

from qball_gcs import FaultPipeline, iter_telemetry, load_vehicle_config, open_log
from sitl.flight_log import record_flight
from sitl.plant.faults import ScheduledFault
from sitl.plant.simulation import Simulation


def simulated_log(folder: Path, config) -> Path:
    sim = Simulation(config.vehicle, seed=1)
    sim.schedule_faults([ScheduledFault(25.0, rotor=3, w=0.3)])
    path = folder / "simulated.tlog"
    record_flight(path, sim, duration_s=40.0)
    return path


def main() -> None:
    preset = sys.argv[2] if len(sys.argv) > 2 else "qball_x4"
    config = load_vehicle_config(preset)
    with tempfile.TemporaryDirectory() as folder:
        log = Path(sys.argv[1]) if len(sys.argv) > 1 else simulated_log(Path(folder), config)
        pipeline = FaultPipeline(config.vehicle, settings=config.fdd)
        for _, sample in iter_telemetry(open_log(log)):  # a tlog or a PX4 ULog
            for event in pipeline.feed(sample):
                print(event)
        for event in pipeline.flush():
            print(event)


if __name__ == "__main__":
    main()
