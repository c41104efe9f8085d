"""Evaluations of every stage against ground truth stored with the data (agg_core.truth).

Each `agg eval WHAT` verb lives here (agg_eval.cli), with the metric code it runs: a rig
install of the perception packages needs none of it, and nothing here imports the simulator
(agg_capture): a dataset or bag carries its own truth, written once by `agg sim`."""
