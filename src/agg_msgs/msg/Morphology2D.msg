# 2D morphology of one particle silhouette (dissertation ch. 5 and 6).
# Lengths in metres, areas in square metres, computed in the image plane after scaling
# by scale_m_per_px. Ratios are dimensionless. NaN marks a value that could not be computed.

float64 scale_m_per_px               # metres per pixel used for the conversion (0 if uncalibrated)
float64 area_m2                      # silhouette area
float64 perimeter_m                  # contour perimeter
float64 equivalent_diameter_m        # ESD = 2 * sqrt(area / pi)
float64 feret_max_m                  # longest Feret (caliper) diameter, L_max
float64 feret_min_m                  # shortest Feret diameter perpendicular to L_max, L_min
float64 flat_elongated_ratio         # 2D FER = L_max / L_min (>= 1)
float64 circularity                  # 4 pi A / P^2 (1 for a circle)
float64 orientation_rad              # direction of L_max, image x axis towards y axis
