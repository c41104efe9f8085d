"""A compact Mask R-CNN (torchvision) for dense aggregate photos (seed ch. 5), sized to
train from scratch and to ship as one weight file under 50 MB.

torchvision's Mask R-CNN with a ResNet-18 FPN of 128 channels, a 256-wide box head and a
128-channel mask head: classes background, rock, calibration ball. No pretrained weights
can be downloaded here, so everything starts from random initialisation (seeded).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from agg_core.training import float_state, half_state, read_saved_model
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import resnet_fpn_backbone
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.ops import MultiScaleRoIAlign

__all__ = ["CLASSES", "MaskRCNNConfig", "build_model", "load_model", "save_model"]

CLASSES = ("background", "rock", "calibration_ball")


@dataclass(frozen=True)
class MaskRCNNConfig:
    backbone: str = "resnet18"
    fpn_channels: int = 128
    box_head_width: int = 256
    mask_head_channels: int = 128
    min_size: int = 512                 # images are resized so the short side is this (tiles: the tile)
    max_size: int = 768
    detections_per_image: int = 300     # stockpile photos hold a few hundred rocks
    score_threshold: float = 0.05       # kept for evaluation; the node applies the seed's 0.7
    # stockpile photos are full of rocks 10-30 px across: torchvision's default smallest
    # anchor (32 px) would leave them without a positive anchor, so each level starts lower
    anchor_sizes: tuple[int, ...] = (16, 32, 64, 128, 256)


def build_model(config: MaskRCNNConfig = MaskRCNNConfig(), *, seed: int = 0) -> MaskRCNN:
    torch.manual_seed(seed)
    # torchvision's default frozen batch norm is an identity on random weights; training from
    # scratch needs a real normalisation, and group norm does not depend on the batch of 2
    backbone = resnet_fpn_backbone(backbone_name=config.backbone, weights=None, trainable_layers=5,
                                   norm_layer=lambda channels: torch.nn.GroupNorm(32, channels))
    # narrow the FPN: rebuild it with fewer output channels
    from torchvision.ops.feature_pyramid_network import FeaturePyramidNetwork, LastLevelMaxPool

    in_channels = [backbone.fpn.inner_blocks[i][0].in_channels for i in range(len(backbone.fpn.inner_blocks))]
    backbone.fpn = FeaturePyramidNetwork(in_channels, config.fpn_channels, extra_blocks=LastLevelMaxPool())
    backbone.out_channels = config.fpn_channels
    box_roi_pool = MultiScaleRoIAlign(["0", "1", "2", "3"], output_size=7, sampling_ratio=2)
    mask_roi_pool = MultiScaleRoIAlign(["0", "1", "2", "3"], output_size=14, sampling_ratio=2)
    box_head = TwoMLPHead(config.fpn_channels * 7 * 7, config.box_head_width)
    box_predictor = FastRCNNPredictor(config.box_head_width, len(CLASSES))
    mask_head = MaskRCNNHeads(config.fpn_channels, [config.mask_head_channels] * 4, 1)
    mask_predictor = MaskRCNNPredictor(config.mask_head_channels, config.mask_head_channels, len(CLASSES))
    anchors = AnchorGenerator(tuple((size,) for size in config.anchor_sizes), ((0.5, 1.0, 2.0),) * len(config.anchor_sizes))
    return MaskRCNN(backbone, num_classes=None, min_size=config.min_size, max_size=config.max_size,
                    rpn_anchor_generator=anchors,
                    box_roi_pool=box_roi_pool, box_head=box_head, box_predictor=box_predictor,
                    mask_roi_pool=mask_roi_pool, mask_head=mask_head, mask_predictor=mask_predictor,
                    box_detections_per_img=config.detections_per_image, box_score_thresh=config.score_threshold)


def save_model(path, model: MaskRCNN, config: MaskRCNNConfig, metadata: dict | None = None) -> None:
    """Weights in float16 (half the size; inference casts back) with the config."""
    state = half_state(model.state_dict())
    torch.save({"architecture": "maskrcnn", "config": asdict(config), "state_dict": state,
                "metadata": metadata or {}}, path)


def load_model(path, *, device: str = "cpu") -> tuple[MaskRCNN, MaskRCNNConfig, dict]:
    # the committed file predates the architecture label
    checkpoint = read_saved_model(path, "maskrcnn", device=device, unlabelled_ok=True)
    settings = checkpoint["config"]
    config = MaskRCNNConfig(**{**settings, "anchor_sizes": tuple(settings.get("anchor_sizes", MaskRCNNConfig.anchor_sizes))})
    model = build_model(config)
    model.load_state_dict(float_state(checkpoint["state_dict"]))
    return model.to(device).eval(), config, checkpoint.get("metadata", {})
