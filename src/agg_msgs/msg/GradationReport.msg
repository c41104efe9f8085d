# Gradation (size distribution) of a sample of particles.
std_msgs/Header header               # stamp of the newest contributing observation

string sample_id                     # stockpile, belt section or session the sample belongs to
string size_metric                   # metric binned, e.g. "equivalent_diameter_m" or "mass_kg"
string size_unit                     # unit of bin_edges ("m" or "kg")
string weighting                     # "count" or "mass": what percent_passing accumulates
float64[] bin_edges                  # ascending edges, len(counts) + 1, in size_unit
uint32[] counts                      # particles per bin [edge_i, edge_i+1)
float64[] percent_passing            # percent (0-100) finer than each upper edge, len(counts)
float64[] d_percents                 # the percents passing of d_values: 10, 15, 30, 50, 60, 85, 90, 100
float64[] d_values                   # size (size_unit) at each d_percent, by weighting: read on the sample's
                                     # own cumulative curve (rocks sorted, log size interpolated between
                                     # them), not on the bins; NaN for an empty sample
agg_msgs/MetricSummary[] summaries   # per-metric statistics of the sample
uint32 sample_size                   # particles in the sample after filtering
uint32 rejected_count                # particles dropped by the filters
string[] filters_applied             # e.g. "shape_percentage>=0.5", "touches_border=false"

# The verdict against a specification class (agg_core.specs), where the node names one (its
# `spec` parameter); spec empty: none checked. Per control point, SI (m or kg): its limits, D
# on the sample's own curve and its 95% bootstrap interval over the rocks, and pass / fail /
# undecided (the sample too small to tell).
string spec                          # the class, e.g. "FP14-3"
string spec_standard                 # e.g. "FHWA FP-14 Table 705-1, intermediate dimension"
string spec_measure                  # intermediate_dimension, mass, ...; spec_basis: count or mass
string spec_basis
string spec_verdict                  # pass | fail | undecided
float64[] spec_percents
float64[] spec_low
float64[] spec_high
float64[] spec_d_values
float64[] spec_ci_low
float64[] spec_ci_high
string[] spec_point_verdicts
