# A particle's partial observation and its completed 3D shape.
std_msgs/Header header               # stamp and frame of the source cloud

uint32 id                            # same id as the Instance3D it was completed from
sensor_msgs/PointCloud2 partial      # observed points (x, y, z float32, m)
sensor_msgs/PointCloud2 completed    # completed shape points (x, y, z float32, m); empty when diagnosed
float32 shape_percentage             # visible fraction of the particle in [0, 1] (seed ch. 10); NaN if unknown
float32 instance_score               # the segmenter's confidence in the instance (Instance3D.score)
bool accepted                        # completed, and passed the shape-percentage and instance-score filters
string diagnostic                    # why the rock was not completed or measured; empty when it was
agg_msgs/Morphology3D morphology     # morphology of the completed shape (raw, no correction)
float64 density_kg_m3                # density used for the mass estimate
float64 estimated_mass_kg            # morphology.volume_m3 * density_kg_m3 (raw)
agg_msgs/VolumeCorrection volume_correction  # optional correction of systematic underestimation (factor 1: none)
float64 corrected_volume_m3          # morphology.volume_m3 * volume_correction.factor
float64 corrected_mass_kg            # corrected_volume_m3 * density_kg_m3
