"""What a recorder killed without warning loses: `agg record` SIGKILLed mid-stream.

    .venv/bin/python tools/bench_recorder_kill.py --kills 5
    (make bench runs it)

Two streams: 40 Hz 640 x 480 rgb8 images (37 MB/s: chunks fill at 1 MiB) and 10 Hz 64 x 48
ones (92 kB/s: chunks close at the one-second checkpoint). Each try plays one into `agg
record` on an isolated ROS domain, kills the recorder with SIGKILL after a random 3-6 s, reads back what
is on disk (agg_tools.bag.BagReader reads a killed file record by record), and measures the
loss as the time from the last message on disk (its receive time) to the kill, then repairs
the bag with `agg bag reindex` and checks the mcap library's ordinary reader reads it all.
Prints one JSON line per stream: the chunk settings, the loss per try, median and max.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kills", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    from agg_core.errors import BagError
    from agg_tools.bag import BagReader
    from agg_tools.bag.writer import DEFAULT_CHUNK_SIZE
    from agg_tools.ros.recorder import RecordOptions
    from agg_tools.testing.bags import write_image_bag
    from agg_tools.testing.replay import ReplayHarness
    from mcap.reader import make_reader

    rng = np.random.default_rng(args.seed)
    streams = (("40 Hz 640x480 rgb8 (37 MB/s)", 640, 480, 40.0), ("10 Hz 64x48 rgb8 (92 kB/s)", 64, 48, 10.0))
    with tempfile.TemporaryDirectory(prefix="agg-kill-") as scratch:
        scratch = Path(scratch)
        for label, width, height, rate_hz in streams:
            source = write_image_bag(scratch / f"stream{width}", count=int(rate_hz * 10), width=width, height=height,
                                     rate_hz=rate_hz, seed=1)
            losses, recovered = [], []
            for attempt in range(args.kills):
                harness = ReplayHarness(scratch / f"try{width}_{attempt}")
                try:
                    output = scratch / f"killed{width}_{attempt}"
                    recorder = harness.agg("record", "-o", str(output), "/camera/image_raw", name="recorder")
                    player = harness.agg("play", str(source), "--wait-for-subscribers", "60", name="player")
                    recorder.wait_for_line("recording /camera/image_raw", 60)
                    time.sleep(float(rng.uniform(3.0, 6.0)))
                    killed_at = time.time_ns()
                    recorder.kill()
                    player.wait(120)
                    times = []
                    try:
                        times.extend(m.log_time_ns for m in BagReader(output).messages())
                    except BagError:
                        pass                      # the truncated tail: expected
                    losses.append((killed_at - max(times)) / 1e9 if times else float("inf"))
                    recovered.append(len(times))
                    code, text = harness.run_agg("bag", "reindex", str(output))
                    if code != 0:
                        raise SystemExit(f"reindex failed: {text}")
                    with open(next(output.glob("*.mcap")), "rb") as stream:
                        readable = sum(1 for _ in make_reader(stream).iter_messages())
                    if readable != len(times):
                        raise SystemExit(f"after reindex the ordinary reader reads {readable} of {len(times)}")
                finally:
                    harness.close()
            print(json.dumps({"stream": label, "checkpoint_period_s": RecordOptions.checkpoint_period_s,
                              "chunk_size_bytes": DEFAULT_CHUNK_SIZE, "kills": args.kills,
                              "recovered_messages": recovered, "loss_s": [round(x, 3) for x in losses],
                              "loss_median_s": round(statistics.median(losses), 3), "loss_max_s": round(max(losses), 3),
                              "reindexed_and_read_by_mcap": True}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
