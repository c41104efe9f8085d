"""`agg` verbs contributed by agg_capture (entry point group agg.verbs)."""
