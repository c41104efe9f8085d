"""bag_player: plays a bag into the graph as a node of a launch file (the `agg play` core)."""

from __future__ import annotations

import signal
import sys
import threading
from dataclasses import dataclass

from agg_core.errors import AggError
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_tools.bag import BagReader
from agg_tools.ros.player import BagPlayer, PlayOptions, parse_topic_subscribers
from rclpy.executors import SingleThreadedExecutor


@dataclass(frozen=True)
class BagPlayerParameters:
    bag: str = ""
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    start_s: float = 0.0
    duration_s: float = -1.0               # negative: the whole bag
    wait_for_subscribers_s: float = 10.0
    min_subscribers: int = 1
    delay_s: float = 0.0
    wait_for_topics: tuple[str, ...] = ()
    linger_s: float = 30.0


_DESCRIPTIONS = {
    "bag": "bag folder or .mcap file to play",
    "rate": "playback speed factor",
    "loop": "play again from the start until shut down",
    "topics": "bag topics to play (empty: all)",
    "start_s": "skip this many seconds of the bag's beginning",
    "duration_s": "play only this many seconds (negative: all)",
    "wait_for_subscribers_s": "max wait for every topic to have min_subscribers",
    "min_subscribers": "matched subscribers each topic waits for (e.g. a node and a recorder)",
    "delay_s": "then wait this long before playing (a recorder of the nodes' outputs discovers them)",
    "wait_for_topics": "graph topics TOPIC or TOPIC:N that must have N subscribers (default 1) before playing, "
                       "within wait_for_subscribers_s: the downstream nodes and the recorder subscribed",
    "linger_s": "max wait for reliable subscribers to acknowledge everything",
}


class BagPlayerNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("bag_player")
        self.parameters = declare_dataclass_parameters(self, BagPlayerParameters, _DESCRIPTIONS)

    def build_player(self) -> BagPlayer:
        p = self.parameters
        if not p.bag:
            raise AggError("parameter 'bag' is empty: give the bag to play")
        options = PlayOptions(rate=p.rate, loop=p.loop, topics=p.topics or None, start_offset_s=p.start_s,
                              duration_s=None if p.duration_s < 0 else p.duration_s,
                              wait_for_subscribers_s=p.wait_for_subscribers_s, min_subscribers=p.min_subscribers,
                              linger_s=p.linger_s, delay_s=p.delay_s,
                              wait_for_topics=parse_topic_subscribers(p.wait_for_topics,
                                                                              source="parameter wait_for_topics"))
        return BagPlayer(self, BagReader(p.bag), options)


def _play(node: BagPlayerNode) -> None:
    player = node.build_player()
    signal.signal(signal.SIGINT, lambda *_: player.request_stop())
    signal.signal(signal.SIGTERM, lambda *_: player.request_stop())
    # the playing loop paces itself; an executor beside it serves the node's parameter
    # services (ros2 param get/list/describe answer while the bag plays)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, name="bag_player_services", daemon=True)
    spinner.start()
    try:
        stats = player.play()
    finally:
        executor.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)
    node.get_logger().info(f"published {stats.messages} messages on {len(stats.per_topic)} topics "
                           f"in {stats.wall_s:.2f} s")


def main(args=None) -> int:
    return run_node(BagPlayerNode, sys.argv if args is None else args, task=_play, own_signals=True)
