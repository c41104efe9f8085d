# Quality of one multi-view reconstruction (agg_recon3d multiview_reconstruction).
std_msgs/Header header               # frame of the cloud and poses; stamp of the last image used
bool ok                              # false: no cloud was published, `message` says why
string message
uint32 images                        # keyframes given to structure from motion
uint32 registered                    # of them, registered by SfM
uint64[] registered_stamps_ns        # keyframes registered, in the order of camera_poses
uint64[] unregistered_stamps_ns      # keyframes SfM could not register
float64 reprojection_error_px        # mean over the sparse model
string matching                      # exhaustive | sequential
string scale_reference               # markers | ball | none
string frame                         # markers (ground frame) | sfm_scaled (ball) | sfm_unscaled
float64 scale_m_per_unit             # NaN when no scale was solved
float64 scale_residual               # markers: relative disagreement of the two measured legs; ball: spread over views
uint32 stereo_pairs                  # rectified pairs matched by dense stereo
uint32 points                        # points in the published cloud
uint32 ground_points_removed
float64 seconds                      # reconstruction time
uint32 images_received               # images of this batch (keyframes and skipped)
uint32 images_skipped                # not kept as keyframes: blurred, or too little motion since the last
