"""The `agg` command: play, record, echo, topic, bag, launch."""
