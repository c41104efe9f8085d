"""pile_volume: a stockpile's bulk volume above its base and its tonnage, per cloud (the
algorithm of `agg volume`, agg_core.volume, as WebODM, Pix4D and CloudCompare give it).

Subscribes `cloud_topic` (sensor_msgs/PointCloud2, float x, y, z in m: the LiDAR rig's merged
map cloud or the UAV graph's reconstructed one; cell_height surface also needs float vp_x,
vp_y, vp_z, each point's scanner origin, as cloud_merge publishes them). Per cloud publishes
  volume   agg_msgs/StockpileVolume: volume, footprint and height above the base (a plane
           fitted to the ground around the pile, to the lowest points of the cloud's edge, or
           through the points on a polygon), the grid cell, and the mass from a bulk density
           or from Gs and a porosity; a cloud whose volume cannot be measured (no ground in
           view, too few points) is answered with ok false and the reason, and diagnosed.
Bad clouds (no x/y/z, wrong layout, empty, over max_points) are refused with a diagnostic and
the next one is served.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from agg_core.errors import UsageError
from agg_core.volume import BASES, CELL_HEIGHTS, SurfaceSettings, bulk_density, pile_volume
from agg_ros.agg_convert import pile_volume_to_msg
from agg_ros.convert import DEFAULT_MAX_CLOUD_POINTS, ConversionError, pointcloud2_to_xyz_viewpoints, stamp_to_ns
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_ros.qos import RESULT_QOS
from agg_ros.worker import BoundedWorker, WorkItem
from sensor_msgs.msg import PointCloud2

from agg_msgs.msg import StockpileVolume


@dataclass(frozen=True)
class PileVolumeParameters:
    cloud_topic: str = "cloud"
    base: str = "plane"
    polygon_xy: tuple[float, ...] = ()
    cell_m: float = 0.01
    cell_height: str = "mean"
    surface_max_edge_m: float = SurfaceSettings.max_edge_m
    surface_free_space_margin_m: float = SurfaceSettings.free_space_margin_m
    surface_layer_gap_m: float = SurfaceSettings.layer_gap_m
    bulk_density_kg_m3: float | None = None
    specific_gravity: float | None = None
    porosity: float | None = None
    sample_id: str = "pile"
    max_points: int = DEFAULT_MAX_CLOUD_POINTS
    sensor_qos: str = "auto"
    queue_depth: int = 2
    drop_policy: str = "oldest"


_DESCRIPTIONS = {
    "cloud_topic": "PointCloud2 of the pile and the ground around it (x, y, z float in m)",
    "base": f"base surface: {', '.join(BASES)} (the ground plane around the pile, RANSAC; a plane through the "
            "lowest points of the cloud's edge; a plane through the points on polygon_xy, volume inside it)",
    "polygon_xy": "the surveyed area's vertices x0, y0, x1, y1, ... in m in the cloud's frame, the volume counted "
                  "inside it (empty: all the cloud; base polygon needs it, its edge the base's)",
    "cell_m": "grid cell edge of the 2.5D height map in m",
    "cell_height": f"a cell's height from its points: {', '.join(CELL_HEIGHTS)} (surface: of each scanner's surface, "
                   "for a merged LiDAR cloud with its points' scanner origins, vp_x, vp_y, vp_z, as cloud_merge "
                   "publishes it)",
    "surface_max_edge_m": "cell_height surface: a scanner's triangles with a longer edge (m) span a jump in range and "
                          "are dropped (longer for a scanner whose rays land further apart)",
    "surface_free_space_margin_m": "cell_height surface: a triangle another scanner's ray passes through more than "
                                   "this (m) short of its return is dropped",
    "surface_layer_gap_m": "cell_height surface: the scanners' surfaces within this (m) of the highest are averaged "
                           "(longer for noisier ranges)",
    "bulk_density_kg_m3": "the pile's bulk density for its mass (unset: from specific_gravity and porosity, or no "
                          "mass)",
    "specific_gravity": "Gs of the rock, with porosity, for the bulk density",
    "porosity": "the pile's porosity (0 to 1), with specific_gravity",
    "sample_id": "sample name carried in every StockpileVolume",
    "max_points": "larger clouds are refused with a diagnostic before they are decoded",
    "sensor_qos": "sensor inputs: auto (reliable, switched to best effort when a publisher offers only that, as "
                  "most drivers do), reliable or best_effort",
    "queue_depth": "clouds waiting to be measured; beyond it one is dropped (counted, diagnosed)",
    "drop_policy": "which cloud a full queue drops: oldest or newest",
}


class PileVolumeNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("pile_volume")
        p = declare_dataclass_parameters(self, PileVolumeParameters, _DESCRIPTIONS)
        if p.base not in BASES:
            raise UsageError(f"parameter base={p.base!r}: one of {', '.join(BASES)}")
        if p.cell_height not in CELL_HEIGHTS:
            raise UsageError(f"parameter cell_height={p.cell_height!r}: one of {', '.join(CELL_HEIGHTS)}")
        if not p.cell_m > 0:
            raise UsageError(f"parameter cell_m={p.cell_m}: must be positive")
        try:
            self.surface = SurfaceSettings(max_edge_m=p.surface_max_edge_m, free_space_margin_m=p.surface_free_space_margin_m,
                                           layer_gap_m=p.surface_layer_gap_m)
        except ValueError as error:
            raise UsageError(f"parameters surface_*: {error}") from None
        self.polygon = None
        if p.base == "polygon" or p.polygon_xy:
            if len(p.polygon_xy) < 6 or len(p.polygon_xy) % 2:
                raise UsageError(f"parameter polygon_xy: a polygon needs three or more x, y pairs (got "
                                 f"{len(p.polygon_xy)} numbers)")
            self.polygon = np.asarray(p.polygon_xy, float).reshape(-1, 2)
        self.density = None
        if any(v is not None for v in (p.bulk_density_kg_m3, p.specific_gravity, p.porosity)):
            try:
                self.density = bulk_density(bulk_density_kg_m3=p.bulk_density_kg_m3,
                                            specific_gravity=p.specific_gravity, porosity=p.porosity)
            except ValueError as error:
                raise UsageError(f"parameters bulk_density_kg_m3, specific_gravity, porosity: {error}") from None
        self.parameters = p
        self.diagnostics = NodeDiagnostics(self)
        self.worker = BoundedWorker("pile_volume_worker", self._measure, self.diagnostics, depth=p.queue_depth,
                                    policy=p.drop_policy, what="cloud", why_slow="measuring is slower than the clouds")
        self.publisher = self.create_publisher(StockpileVolume, "volume", RESULT_QOS)
        # input last: whoever sees our subscription (a player) finds the output announced
        self.create_sensor_subscription(PointCloud2, p.cloud_topic, self.on_cloud, mode=p.sensor_qos)
        density = f"bulk density {self.density:g} kg/m^3" if self.density is not None else "no bulk density"
        self.get_logger().info(f"pile volume of {p.cloud_topic}: base {p.base}, {p.cell_m:g} m cells, {density}")

    def on_cloud(self, message: PointCloud2) -> None:
        self.diagnostics.count("received")
        stamp = stamp_to_ns(message.header.stamp)
        try:
            xyz, viewpoints = pointcloud2_to_xyz_viewpoints(message, max_points=self.parameters.max_points)
            if len(xyz) == 0:
                raise ConversionError("empty cloud (0 finite points)")
            if self.parameters.cell_height == "surface" and viewpoints is None:
                raise ConversionError("no fields vp_x, vp_y, vp_z (each point's scanner origin, as cloud_merge "
                                      "publishes them): cell_height surface needs them")
        except ConversionError as error:
            self.diagnostics.diagnose("cloud", f"cloud at {stamp} ns refused: {error}", stamp_ns=stamp)
            return
        self.diagnostics.inspect("cloud", message)
        self.worker.submit(WorkItem((xyz.astype(np.float64), viewpoints, message.header), stamp))

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()

    def _measure(self, item: WorkItem) -> None:
        xyz, viewpoints, header = item.payload
        p = self.parameters
        try:
            volume = pile_volume(xyz, base=p.base, cell_m=p.cell_m, polygon_xy=self.polygon, cell_height=p.cell_height,
                                 viewpoints=viewpoints if p.cell_height == "surface" else None, surface=self.surface)
        except ValueError as error:
            self.diagnostics.diagnose("cloud", f"cloud at {item.stamp_ns} ns: no volume: {error}", stamp_ns=item.stamp_ns)
            self.publisher.publish(pile_volume_to_msg(None, header, sample_id=p.sample_id, cell_height=p.cell_height,
                                                      bulk_density_kg_m3=self.density, failure=str(error)))
            return
        self.publisher.publish(pile_volume_to_msg(volume, header, sample_id=p.sample_id, cell_height=p.cell_height,
                                                  bulk_density_kg_m3=self.density))
        self.diagnostics.count("answered")
        mass = f", {volume.volume_m3 * self.density / 1000:.3f} t" if self.density is not None else ""
        self.get_logger().info(f"cloud at {item.stamp_ns} ns: {volume.volume_m3:.4f} m^3 over "
                               f"{volume.footprint_m2:.3f} m^2{mass}")


def main(args=None) -> int:
    return run_node(PileVolumeNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
