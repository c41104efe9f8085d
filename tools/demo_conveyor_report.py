"""Print each rock the demo measured (from the recorded /conveyor/particle_volume) beside
its ground truth: `tools/demo_conveyor_report.py RECORDED_BAG GROUND_TRUTH_JSON`."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from agg_ros.convert import stamp_to_ns
from agg_tools.testing import read_bag_messages


def main() -> int:
    recorded, truth_path = Path(sys.argv[1]), Path(sys.argv[2])
    truth = {t["stamp_ns"]: t for t in json.loads(truth_path.read_text())["triplets"]}
    volumes = read_bag_messages(recorded, ["/conveyor/particle_volume"]).of("/conveyor/particle_volume")
    rocks = [t for t in truth.values() if t["kind"] == "rock"]
    print(f"{len(volumes)} of {len(rocks)} rock triplets measured")
    for message in volumes:
        true = truth[stamp_to_ns(message.header.stamp)]
        error = 100 * (message.volume_m3 / true["volume_m3"] - 1)
        print(f"  {true['particle_id']} orientation {true['orientation']} ({true['light']}): volume "
              f"{message.volume_m3 * 1e6:7.1f} cm^3 (true {true['volume_m3'] * 1e6:7.1f}, {error:+5.1f}%), mass "
              f"{message.estimated_mass_kg:.2f} kg (true {true['mass_kg']:.2f}); hand-measurement cuboid "
              f"{message.cuboid_volume_m3 * 1e6:7.1f} cm^3")
    return 0 if len(volumes) == len(rocks) else 1


if __name__ == "__main__":
    sys.exit(main())
