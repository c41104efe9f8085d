# FHWA, Standard Specifications for Construction of Roads and Bridges on Federal Highway
# Projects (FP-14), Table 705-1, "Gradation Requirements for Riprap": classes 1 to 7, the range
# of each rock's intermediate dimension at 100, 85, 50 and 15 percent of the rocks equal or
# smaller by count. Classes 8 to 10 of the table are not transcribed here.
standard: FHWA FP-14 Table 705-1, intermediate dimension
basis: count
measure: intermediate_dimension
unit: in
classes:
  FP14-1: [[15, 3, 6], [50, 5, 8], [85, 7, 11], [100, 9, 15]]
  FP14-2: [[15, 6, 8], [50, 8, 11], [85, 11, 15], [100, 15, 21]]
  FP14-3: [[15, 8, 10], [50, 11, 14], [85, 15, 19], [100, 21, 27]]
  FP14-4: [[15, 9, 12], [50, 14, 17], [85, 19, 23], [100, 27, 33]]
  FP14-5: [[15, 11, 15], [50, 17, 20], [85, 23, 28], [100, 33, 39]]
  FP14-6: [[15, 13, 17], [50, 20, 23], [85, 28, 32], [100, 39, 45]]
  FP14-7: [[15, 15, 20], [50, 23, 28], [85, 32, 38], [100, 45, 54]]
