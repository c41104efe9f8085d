"""Pure code shared by the graph: message conversions, units, morphology, bag I/O, the agg CLI and launcher."""
