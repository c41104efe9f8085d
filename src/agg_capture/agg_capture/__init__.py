"""Sensors: bag replay and recording nodes, and the simulated aggregate world."""
