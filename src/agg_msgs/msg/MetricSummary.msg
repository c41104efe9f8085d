# Summary statistics of one per-particle metric over a sample.
string name                          # metric name, e.g. "equivalent_diameter_m", "flat_elongated_ratio"
string unit                          # SI unit of the metric ("m", "m^3", "kg", "" for ratios)
uint32 count                         # number of finite values summarised
float64 mean
float64 std                          # population standard deviation
float64 min
float64 max
float64[] percentiles                # percentile levels in [0, 100], e.g. [10, 50, 60, 90]
float64[] percentile_values          # the metric at each level (unit as above)
