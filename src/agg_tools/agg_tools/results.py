"""The measured rocks of a results bag (what a graph's recorder wrote), as agg_core.rocks rows:
stockpile_2d's instances, three_view's particle volumes and shape_completion's completed
rocks, each with the filters of the gradation recorded beside it (same namespace)."""

from __future__ import annotations

from pathlib import Path

from agg_core.errors import UsageError
from agg_core.rocks import RockRow

__all__ = ["ROCK_TYPES", "rocks_of_bag"]

ROCK_TYPES = {"agg_msgs/msg/Instance2DArray": "photo", "agg_msgs/msg/CompletedShapeArray": "completed",
              "agg_msgs/msg/ParticleVolume": "three_view"}


def _namespace(topic: str) -> str:
    return topic.rsplit("/", 1)[0]


def rocks_of_bag(bag: Path) -> list[RockRow]:
    """Every measured rock of the bag, in recording order. A bag without any of ROCK_TYPES is
    a UsageError naming the topics it has."""
    from agg_ros.agg_convert import completed_to_rows, instances2d_to_rows, particle_volume_to_row

    from agg_tools.bag import BagReader
    from agg_tools.ros.types import decoded_messages

    bag = Path(bag)
    if not bag.exists():
        raise UsageError(f"{bag}: no such bag")
    topics = BagReader(bag).topics
    rock_topics = [name for name, info in topics.items() if info.type in ROCK_TYPES]
    if not rock_topics:
        listed = ", ".join(f"{name} ({info.type})" for name, info in sorted(topics.items())) or "none"
        raise UsageError(f"{bag}: no measured rocks recorded (topics of {', '.join(ROCK_TYPES)}); it has {listed}")
    gradations = {}
    for topic, _, message in decoded_messages(bag, type_name="agg_msgs/msg/GradationReport"):
        if topic.endswith("/gradation"):
            gradations[_namespace(topic)] = (message.sample_id, list(message.filters_applied))
    rows: list[RockRow] = []
    for topic, _, message in decoded_messages(bag, rock_topics):
        sample_id, filters = gradations.get(_namespace(topic), ("", []))
        kind = ROCK_TYPES[topics[topic].type]
        if kind == "photo":
            rows += instances2d_to_rows(message, source=topic, sample_id=sample_id, filters=filters)
        elif kind == "completed":
            rows += completed_to_rows(message, source=topic, sample_id=sample_id, filters=filters)
        else:
            rows.append(particle_volume_to_row(message, source=topic, sample_id=sample_id))
    return rows
