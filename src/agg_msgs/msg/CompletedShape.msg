# A particle's partial observation and its completed 3D shape.
std_msgs/Header header               # stamp and frame of the source cloud

uint32 id                            # same id as the Instance3D it was completed from
sensor_msgs/PointCloud2 partial      # observed points (x, y, z float32, m)
sensor_msgs/PointCloud2 completed    # completed shape points (x, y, z float32, m)
float32 shape_percentage             # visible fraction of the particle in [0, 1]
bool accepted                        # passed the shape-percentage filter
agg_msgs/Morphology3D morphology     # morphology of the completed shape
float64 density_kg_m3                # density used for the mass estimate
float64 estimated_mass_kg            # volume_m3 * density_kg_m3
