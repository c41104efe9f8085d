# Gradation (size distribution) of a sample of particles.
std_msgs/Header header               # stamp of the newest contributing observation

string sample_id                     # stockpile, belt section or session the sample belongs to
string size_metric                   # metric binned, e.g. "equivalent_diameter_m" or "mass_kg"
string size_unit                     # unit of bin_edges ("m" or "kg")
string weighting                     # "count" or "mass": what percent_passing accumulates
float64[] bin_edges                  # ascending edges, len(counts) + 1, in size_unit
uint32[] counts                      # particles per bin [edge_i, edge_i+1)
float64[] percent_passing            # percent (0-100) finer than each upper edge, len(counts)
agg_msgs/MetricSummary[] summaries   # per-metric statistics of the sample
uint32 sample_size                   # particles in the sample after filtering
uint32 rejected_count                # particles dropped by the filters
string[] filters_applied             # e.g. "shape_percentage>=0.5", "touches_border=false"
