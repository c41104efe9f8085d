# 3D morphology of one particle (dissertation ch. 6 and 10). SI units; NaN when unknown.
float64 volume_m3                    # enclosed volume
float64 surface_area_m2              # surface area
float64 equivalent_spherical_diameter_m  # ESD = (6 V / pi)^(1/3)
float64 shortest_dimension_m         # a: shortest edge of the minimum-volume bounding box
float64 intermediate_dimension_m     # b
float64 longest_dimension_m          # c
float64 flat_elongated_ratio         # 3D FER = c / a (>= 1)
float64 sphericity                   # (36 pi V^2)^(1/3) / A (1 for a sphere)
