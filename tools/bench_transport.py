"""Transport benchmark: play -> record throughput over DDS with the shipped profile.

    make bench            (or .venv/bin/python tools/bench_transport.py [--images N] [--clouds N])

For each payload a bag is written, played as fast as reliable flow control allows (stamps
1 ms apart, --rate 1) into `agg record` in another process, and the recording is
compared with the bag. Prints MB/s and messages/s of the player (first publish to last
acknowledgement), the recorder's write rate, and the messages lost (sent - recorded) and
bad (recorded twice, out of order or changed).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import tempfile
import time
from pathlib import Path

from agg_tools.bag import BagReader
from agg_tools.testing import ReplayHarness, isolated_ros_environment
from agg_tools.testing.bags import write_cloud_bag, write_image_bag


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _stamps(bag: Path, topic: str) -> list[int]:
    """Header stamps of a topic's messages, read from the CDR directly: after the 4-byte
    encapsulation header, Image and PointCloud2 begin with header.stamp (int32 sec, uint32
    nanosec, little-endian). Decoding whole 3 MB messages would dominate the benchmark."""
    stamps = []
    for message in BagReader(bag).messages(topics=[topic]):
        sec = int.from_bytes(message.data[4:8], "little", signed=True)
        nanosec = int.from_bytes(message.data[8:12], "little")
        stamps.append(sec * 1_000_000_000 + nanosec)
    return stamps


def run_case(harness: ReplayHarness, name: str, bag: Path, topic: str) -> dict:
    sent = _stamps(bag, topic)
    size = sum(len(m.data) for m in BagReader(bag).messages())
    recorder, output = harness.start_recorder([topic], wait_for_topics=False)
    started = time.monotonic()
    code, text = harness.play(bag, "--rate", "1")
    if code != 0:
        raise SystemExit(f"agg play failed ({code}):\n{text}")
    played = re.search(r"published (\d+) messages .* in ([0-9.]+) s", text)
    recorder.interrupt()
    total_s = time.monotonic() - started
    written = re.search(r"first to last write ([0-9.]+) s", recorder.output)
    # the recorder's first write is one message after the player's first publish
    recorder_s = float(written.group(1)) * len(sent) / max(len(sent) - 1, 1)
    received = _stamps(output, topic)
    lost = len(sent) - len(received)
    disorder = 0 if received == sent[: len(received)] else sum(1 for a, b in zip(received, sent) if a != b)
    player_s = float(played.group(2))
    return {"case": name, "messages": len(sent), "mb": size / 1e6, "player_s": player_s,
            "mb_s": size / 1e6 / player_s, "msg_s": len(sent) / player_s, "total_s": total_s,
            "recorded_mb_s": size / 1e6 / max(recorder_s, player_s),
            "lost": lost, "misordered_or_changed": disorder}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clouds", type=int, default=300, help="100k-point PointCloud2 messages (default 300)")
    parser.add_argument("--images", type=int, default=300, help="1 MP rgb8 Image messages (default 300)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per case; the median is reported")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="agg-bench-") as tmp:
        work = Path(tmp)
        harness = ReplayHarness(work, isolated_ros_environment())
        cases = [
            ("PointCloud2 100k xyz (1.2 MB)", write_cloud_bag(work / "clouds", count=args.clouds, points=100_000,
                                                               rate_hz=1000.0), "/lidar/points"),
            ("Image 1 MP rgb8 1280x800 (3.1 MB)", write_image_bag(work / "images", count=args.images, width=1280,
                                                                  height=800, rate_hz=1000.0), "/camera/image_raw"),
        ]
        print(f"machine: {os.cpu_count()} cores, {_cpu()}; python {platform.python_version()}; "
              f"profile {harness.env.get('FASTRTPS_DEFAULT_PROFILES_FILE')}")
        print(f"{'case':36} {'msgs':>5} {'MB':>6} {'play s':>7} {'play MB/s':>9} {'msg/s':>6} "
              f"{'rec MB/s':>8} {'lost':>5} {'bad':>4}")
        for name, bag, topic in cases:
            runs = []
            for _ in range(args.repeats):
                runs.append(run_case(harness, name, bag, topic))
            runs.sort(key=lambda r: r["mb_s"])
            r = runs[len(runs) // 2]
            worst_lost = max(x["lost"] for x in runs)
            worst_bad = max(x["misordered_or_changed"] for x in runs)
            print(f"{r['case']:36} {r['messages']:5d} {r['mb']:6.0f} {r['player_s']:7.2f} {r['mb_s']:9.0f} "
                  f"{r['msg_s']:6.0f} {r['recorded_mb_s']:8.0f} {worst_lost:5d} {worst_bad:4d}")
        harness.close()
        print(f"(median of {args.repeats} runs by play MB/s; lost and bad are the worst run's. play: first publish to "
              "last acknowledgement; rec: the recorder's sustained write rate to disk, the pipeline's end-to-end rate "
              "is the lower of the two)")


if __name__ == "__main__":
    main()
