# Three-view volumetric reconstruction of one isolated particle (dissertation ch. 4).
std_msgs/Header header               # stamp of the image triplet

uint32 id                            # particle id within the session
string[] view_names                  # e.g. ["top", "front", "side"]
float64[] view_scale_m_per_px        # scale of each view from the calibration ball (m/px)
float64[] ball_diameter_px           # equivalent diameter of the calibration ball in each view
string calibration_source            # "calibration_triplet" (captured before) or "in_view"
agg_msgs/Morphology2D[] view_morphology  # 2D morphology of the silhouette in each view
float64[3] dimensions_m              # orthogonality-calibrated dimensions x0, y0, z0 (least squares)
float64 orthogonality_residual_m     # rms residual of the six silhouette extents against them
float64 voxel_size_m                 # edge of one voxel of the reconstruction
float64 raw_volume_m3                # voxel ratio to the ball x ball volume, before corrections
agg_msgs/VolumeCorrection[] corrections  # corrections applied, in order (systematic c1, resolution c2)
float64 volume_m3                    # corrected volume = raw_volume_m3 x product of the factors
agg_msgs/Morphology3D morphology     # 3D morphology of the reconstructed (uncorrected) voxel body
float64 density_kg_m3                # density used for the mass estimate (Gs x 1000)
float64 estimated_mass_kg            # volume_m3 * density_kg_m3
float64[3] midway_dimensions_m       # hand-measurement method: three midway dimensions
float64 cuboid_volume_m3             # hand-measurement method: their product (for comparison)
