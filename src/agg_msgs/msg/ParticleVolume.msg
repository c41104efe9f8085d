# Three-view volumetric reconstruction of one isolated particle (dissertation ch. 4).
std_msgs/Header header               # stamp of the image triplet

uint32 id                            # particle id within the session
string[] view_names                  # e.g. ["top", "front", "side"]
float64[] view_scale_m_per_px        # scale of each view from the calibration reference (m/px)
agg_msgs/Morphology2D[] view_morphology  # 2D morphology of the silhouette in each view
float64 raw_volume_m3                # volume of the reconstructed voxel body before corrections
agg_msgs/VolumeCorrection[] corrections  # corrections applied, in order
float64 volume_m3                    # corrected volume
agg_msgs/Morphology3D morphology     # 3D morphology of the reconstructed body
float64 density_kg_m3                # density used for the mass estimate
float64 estimated_mass_kg            # volume_m3 * density_kg_m3
