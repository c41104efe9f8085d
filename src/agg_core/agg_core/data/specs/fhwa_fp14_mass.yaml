# FHWA FP-14 Table 705-1, "Gradation Requirements for Riprap": classes 1 to 7 by the range of
# each rock's mass at 100, 85, 50 and 15 percent of the rocks equal or smaller by count (the
# table's mass column beside its intermediate dimensions). Classes 8 to 10 are not transcribed.
standard: FHWA FP-14 Table 705-1, rock mass
basis: count
measure: mass
unit: lb
classes:
  FP14-1-MASS: [[15, 2, 18], [50, 10, 42], [85, 28, 110], [100, 59, 270]]
  FP14-2-MASS: [[15, 10, 42], [50, 42, 110], [85, 110, 270], [100, 270, 750]]
  FP14-3-MASS: [[15, 42, 81], [50, 110, 220], [85, 270, 560], [100, 750, 1600]]
  FP14-4-MASS: [[15, 59, 140], [50, 220, 400], [85, 560, 990], [100, 1600, 2900]]
  FP14-5-MASS: [[15, 110, 270], [50, 400, 650], [85, 990, 1800], [100, 2900, 4850]]
  FP14-6-MASS: [[15, 180, 400], [50, 650, 990], [85, 1800, 2650], [100, 4850, 7400]]
  FP14-7-MASS: [[15, 270, 650], [50, 990, 1800], [85, 2650, 4450], [100, 7400, 12800]]
