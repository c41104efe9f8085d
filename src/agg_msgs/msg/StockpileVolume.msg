# Bulk volume and tonnage of a stockpile above its base (agg_complete pile_volume; the
# algorithm of `agg volume`, agg_core.volume), one per cloud.
std_msgs/Header header               # the cloud's frame and stamp
bool ok                              # false: no volume, `message` says why
string message
string sample_id
float64 volume_m3                    # 2.5D volume above the base, on cell_m cells
float64 footprint_m2                 # area of the pile's cells
float64 max_height_m                 # above the base
float64 cell_m                       # grid cell edge
string base                          # plane | lowest | polygon
string cell_height                   # mean | median | max | surface: a cell's height from its points (surface: of each scanner's surface)
float64[4] base_plane                # a, b, c, d of a x + b y + c z + d = 0 (unit normal up), cloud frame
uint32 points                        # points used
uint32 filled_cells                  # cells inside the pile without points, given their neighbours' height
float64 bulk_density_kg_m3           # NaN when none was given
float64 mass_kg                      # volume x bulk density; NaN without a density
