# One correction applied to a three-view volume estimate.
string name                          # e.g. "calibration_ball_scale", "convexity", "view_alignment"
float64 factor                       # multiplicative factor applied to the volume (1 = none)
string detail                        # human-readable note on how the factor was obtained
