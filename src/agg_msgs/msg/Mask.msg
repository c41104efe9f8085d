# A binary instance mask in image coordinates, as COCO run-length encoding or a polygon.
# Exactly one of the two representations is filled; encoding says which.

string ENCODING_RLE = "rle"
string ENCODING_POLYGON = "polygon"

string encoding                      # ENCODING_RLE or ENCODING_POLYGON
uint32 height                        # mask height, pixels (equal to the source image height)
uint32 width                         # mask width, pixels
# RLE: counts of alternating background/foreground runs in column-major (Fortran) order,
# starting with background, as COCO's uncompressed RLE.
uint32[] rle_counts
# Polygon: outer contour vertices (x, y) in pixels, interleaved x0, y0, x1, y1, ...
float32[] polygon_xy
