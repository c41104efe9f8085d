"""A bottom-up instance model for dense aggregate photos: a compact U-Net predicts, per
pixel, the class (background, rock, calibration ball), the boundary between touching
instances and the distance to the instance's edge normalised to its centre; instances are
the watershed of that distance seeded at the confident centres.

Why a second architecture beside the seed's Mask R-CNN: in a stockpile photo the rocks
touch on every side and most are small, which is the setting (dense touching cells) where
distance/boundary models trained from scratch converge in far fewer steps than a
proposal-based detector, and it is fully convolutional, so a whole 1024 x 768 photo runs
in one pass on a CPU. Both sit behind the same segmenter interface and evaluation.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, fields, replace

import cv2
import numpy as np
import scipy.ndimage
import scipy.sparse
import scipy.sparse.csgraph
import skimage.morphology
import skimage.segmentation
import torch
from agg_core.training import float_state, half_state, read_saved_model
from torch import nn

from agg_segment2d.core.instances import Instances
from agg_segment2d.models.registry import RUNTIMES

__all__ = ["OnnxRuntimeNetwork", "UNetConfig", "UNetSegmenter", "build_unet", "convex_fill_rocks",
           "decode_instances", "h_maxima_by_component", "instance_targets", "load_unet", "save_unet", "widen_unet"]

CLASSES = ("background", "rock", "calibration_ball")
OUTPUTS = len(CLASSES) + 2          # class logits, boundary logit, distance logit
#: no photo is enlarged beyond this many pixels for the network (4 x a 1024 x 768 photo)
MAX_WORKING_PIXELS = 4 * 1024 * 768


@dataclass(frozen=True)
class UNetConfig:
    widths: tuple[int, ...] = (16, 32, 64, 96, 128)   # per level; len - 1 downsamplings
    seed_h: float = 0.06            # centre seeds: maxima of the distance at least this prominent ...
    boundary_threshold: float = 0.5  # ... off pixels with a boundary probability above this (1: all)
    # pixels whose foreground probability is above this are rock or ball (chosen on the
    # validation photos: docs/notebook.md)
    foreground_threshold: float = 0.5
    distance_smoothing_px: float = 0.0   # Gaussian sigma on the distance before seeding
    min_area_px: int = 12           # instances smaller than this are dropped (native pixels)
    # rocks whose mean foreground probability (their score) is below this are dropped: the
    # doubtful slivers that drag the size distribution down (saved with the weights, chosen on
    # each training's validation split)
    min_score: float = 0.8
    # photos whose short side is below this are enlarged to it for the network, whose outputs
    # are then averaged back to the photo's pixels and decoded there (0: never); larger photos
    # are left as they are: the network sees rocks best at the size it was trained on (saved
    # with the weights, chosen on each training's validation split)
    min_side_px: int = 720
    # photos whose short side is above this are shrunk to it for the network (0: never), its
    # outputs enlarged back and decoded at the photo's pixels: the network knows rocks at the
    # scale of its training photos, and a 12 MP phone photo's rocks are several times larger;
    # 1024 x 768 and smaller photos are left as they are
    shrink_side_px: int = 1024
    # rocks grown by this many photo pixels into the background around them (never into another
    # rock or the ball) after decoding: on the real belt photos people outline a rock a pixel or
    # two outside the edge the network finds (its masks were a median 7% smaller); 0: as decoded
    # (saved with the weights, chosen on each training's validation split)
    grow_px: int = 0
    # each rock filled out to its convex hull over the background around it (never over another
    # rock or the ball), before growing: rocks are convex where the network's edge is ragged, and
    # people outline them with a few straight strokes (saved with the weights)
    convex_fill: bool = False
    # the watershed between touching rocks runs over the distance minus this much of the
    # boundary probability: the split follows the boundary the network sees, not only the
    # distance's valley (0: the distance alone; saved with the weights)
    boundary_weight: float = 0.0
    # touching instances whose shared border has a mean boundary probability below this are one
    # rock: the watershed cut it at a second peak of its distance where the network saw no edge
    # (0: never merged; saved with the weights)
    merge_below_boundary: float = 0.0
    # each rock's outline smoothed, before the convex fill: its mask blurred by a Gaussian of this
    # sigma (photo pixels) and cut at a half, so a ragged pixel-wide notch or spur goes (0: as
    # decoded; saved with the weights)
    smooth_px: float = 0.0


def merge_unseparated(labels: np.ndarray, boundary: np.ndarray, below: float) -> np.ndarray:
    """Labels (0 background, 1..n) with every pair of touching instances whose shared border
    (4-neighbour pixel pairs, each counted at both pixels) has a mean `boundary` probability
    under `below` joined into one, transitively; labels renumbered 1..m in order of first label.
    By hand over numpy: skimage.graph.rag_boundary builds a networkx graph per photo (0.7 s on a
    1024 x 768 one, more than the whole network pass)."""
    count = int(labels.max()) + 1
    if count < 3:
        return labels
    keys, values = [], []
    for first, second, first_b, second_b in ((labels[:, :-1], labels[:, 1:], boundary[:, :-1], boundary[:, 1:]),
                                             (labels[:-1], labels[1:], boundary[:-1], boundary[1:])):
        touching = (first != second) & (first > 0) & (second > 0)
        low = np.minimum(first[touching], second[touching]).astype(np.int64)
        high = np.maximum(first[touching], second[touching]).astype(np.int64)
        keys.append(low * count + high)
        values.append((first_b[touching] + second_b[touching]) / 2)
    keys, values = np.concatenate(keys), np.concatenate(values)
    if not len(keys):
        return labels
    pairs, inverse = np.unique(keys, return_inverse=True)
    mean = np.bincount(inverse, weights=values) / np.bincount(inverse)
    weak = pairs[mean < below]
    if not len(weak):
        return labels
    graph = scipy.sparse.coo_matrix((np.ones(len(weak)), (weak // count, weak % count)), shape=(count, count))
    _, component = scipy.sparse.csgraph.connected_components(graph, directed=False)
    # label 0 has no edge, so it is a component of its own: renumber the instances' components
    _, renumbered = np.unique(component[1:], return_inverse=True)
    lookup = np.concatenate([[0], renumbered + 1]).astype(np.int32)
    return np.where(labels > 0, lookup[labels], 0).astype(labels.dtype)


def smooth_outlines(labels: np.ndarray, sigma_px: float) -> np.ndarray:
    """Each instance's mask blurred by a Gaussian of `sigma_px` and cut at a half, in its own
    box; where two blurred masks pass a half, the stronger takes the pixel."""
    strongest = np.zeros(labels.shape, np.float32)
    smoothed = np.zeros_like(labels)
    margin = int(np.ceil(3 * sigma_px)) + 1
    height, width = labels.shape
    for index, box in enumerate(scipy.ndimage.find_objects(labels), start=1):
        if box is None:
            continue
        rows = slice(max(box[0].start - margin, 0), min(box[0].stop + margin, height))
        cols = slice(max(box[1].start - margin, 0), min(box[1].stop + margin, width))
        blurred = cv2.GaussianBlur((labels[rows, cols] == index).astype(np.float32), (0, 0), sigma_px)
        window_strength, window_labels = strongest[rows, cols], smoothed[rows, cols]
        taken = (blurred > 0.5) & (blurred > window_strength)
        window_strength[taken] = blurred[taken]
        window_labels[taken] = index
    return smoothed


def convex_fill_rocks(labels: np.ndarray, rock: np.ndarray) -> np.ndarray:
    """Every rock label (1..n, `rock[label - 1]` true) filled out to its convex hull where the
    hull covers background (0), never another instance; the rocks' own boxes only (OpenCV's
    hull of the outline)."""
    filled = labels.copy()
    height, width = labels.shape
    for index, box in enumerate(scipy.ndimage.find_objects(labels), start=1):
        if box is None or not rock[index - 1]:
            continue
        # one pixel of margin: a hull's raster may reach past the outline's box by one
        rows = slice(max(box[0].start - 1, 0), min(box[0].stop + 1, height))
        cols = slice(max(box[1].start - 1, 0), min(box[1].stop + 1, width))
        own = (labels[rows, cols] == index).astype(np.uint8)
        contours, _ = cv2.findContours(own, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        hull = np.zeros_like(own)
        cv2.fillPoly(hull, [cv2.convexHull(np.concatenate(contours))], 1)
        window = filled[rows, cols]
        window[(hull > 0) & (labels[rows, cols] == 0) & (window == 0)] = index
    return filled


def _block(inputs: int, outputs: int, convolutions: int = 2) -> nn.Sequential:
    layers = []
    for index in range(convolutions):
        layers += [nn.Conv2d(inputs if index == 0 else outputs, outputs, 3, padding=1, bias=False),
                   nn.BatchNorm2d(outputs), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class UNet(nn.Module):
    """Widths kept narrow at full resolution, where a CPU spends most of its time; one
    convolution per decoder level."""

    def __init__(self, config: UNetConfig):
        super().__init__()
        widths, depth = config.widths, len(config.widths) - 1
        self.down = nn.ModuleList([_block(3, widths[0])] +
                                  [_block(widths[i], widths[i + 1]) for i in range(depth)])
        self.up = nn.ModuleList([nn.ConvTranspose2d(widths[i + 1], widths[i], 2, stride=2)
                                 for i in reversed(range(depth))])
        self.merge = nn.ModuleList([_block(2 * widths[i], widths[i], 1) for i in reversed(range(depth))])
        self.head = nn.Conv2d(widths[0], OUTPUTS, 1)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        skips, x = [], image
        for level, block in enumerate(self.down):
            x = block(x if level == 0 else nn.functional.max_pool2d(x, 2))
            skips.append(x)
        skips.pop()
        for up, merge in zip(self.up, self.merge):
            x = merge(torch.cat([up(x), skips.pop()], dim=1))
        return self.head(x)


def build_unet(config: UNetConfig = UNetConfig(), *, seed: int = 0) -> UNet:
    torch.manual_seed(seed)
    return UNet(config)


def widen_unet(model: UNet, config: UNetConfig, widths: tuple[int, ...], *, seed: int = 0) -> tuple[UNet, UNetConfig]:
    """The same function in a wider network (Net2WiderNet, Chen, Goodfellow and Shlens 2016):
    every new channel copies an existing one (its convolution, batch norm and transposed
    convolution), and each layer reading a copied channel splits its weight among the copies,
    so the wider network computes what the narrow one did (to float rounding) and a further
    stage starts from the trained network with more capacity. The split is uneven (random
    shares summing to 1) so that the copies get different gradients and grow apart.
    Hand-written: no maintained library widens a torch network."""
    old = tuple(config.widths)
    widths = tuple(int(w) for w in widths)
    if len(widths) != len(old) or any(new < was for new, was in zip(widths, old)):
        raise ValueError(f"widths {widths}: one per level ({len(old)}), none narrower than {old}")
    rng = np.random.default_rng(seed)

    def mapping(was: int, now: int) -> tuple[np.ndarray, np.ndarray]:
        """Old channel of each new one, and each new channel's share of its old one's outflow."""
        source = np.concatenate([np.arange(was), rng.integers(0, was, now - was)])
        shares = np.where(np.bincount(source, minlength=was)[source] > 1, rng.uniform(0.7, 1.3, now), 1.0)
        totals = np.bincount(source, weights=shares, minlength=was)
        return source, shares / totals[source]

    def identity(count: int) -> tuple[np.ndarray, np.ndarray]:
        return np.arange(count), np.ones(count)

    def widen_conv(conv, inputs, outputs, new_conv, transposed=False):
        (in_source, in_share), (out_source, _) = inputs, outputs
        weight = conv.weight.detach()
        if transposed:                                  # (in, out, kh, kw)
            weight = weight[in_source][:, out_source] * torch.as_tensor(in_share, dtype=weight.dtype)[:, None, None, None]
        else:                                           # (out, in, kh, kw)
            weight = weight[out_source][:, in_source] * torch.as_tensor(in_share, dtype=weight.dtype)[None, :, None, None]
        new_conv.weight.data.copy_(weight)
        if conv.bias is not None:
            new_conv.bias.data.copy_(conv.bias.detach()[out_source])

    def widen_norm(norm, outputs, new_norm):
        source = torch.as_tensor(outputs[0])
        for name in ("weight", "bias", "running_mean", "running_var"):
            getattr(new_norm, name).data.copy_(getattr(norm, name).detach()[source])
        new_norm.num_batches_tracked.data.copy_(norm.num_batches_tracked)

    def widen_block(block, new_block, inputs, out_was, out_now):
        """A block's convolutions (each followed by its batch norm); returns its output mapping."""
        convs = [i for i, layer in enumerate(block) if isinstance(layer, nn.Conv2d)]
        for index in convs:
            outputs = mapping(out_was, out_now)
            widen_conv(block[index], inputs, outputs, new_block[index])
            widen_norm(block[index + 1], outputs, new_block[index + 1])
            inputs = outputs
        return inputs

    def joined(first, second, first_count):
        return np.concatenate([first[0], second[0] + first_count]), np.concatenate([first[1], second[1]])

    wide_config = replace(config, widths=widths)
    wide = UNet(wide_config)
    depth = len(old) - 1
    skips, inputs = [], identity(3)
    for level in range(depth + 1):
        inputs = widen_block(model.down[level], wide.down[level], inputs, old[level], widths[level])
        skips.append(inputs)
    skips.pop()
    for step, level in enumerate(reversed(range(depth))):
        upsampled = mapping(old[level], widths[level])
        widen_conv(model.up[step], inputs, upsampled, wide.up[step], transposed=True)
        inputs = widen_block(model.merge[step], wide.merge[step], joined(upsampled, skips.pop(), old[level]),
                             old[level], widths[level])
    widen_conv(model.head, inputs, identity(OUTPUTS), wide.head)
    return wide.train(model.training), wide_config


def instance_targets(labels: np.ndarray, ball_label: int = 1000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel training targets from an instance label image (0 background, rocks
    1..999, the ball `ball_label`, anything above it background): class (0/1/2),
    boundary (1 on the edge pixels of every instance) and the distance to the instance's
    edge divided by that instance's largest distance (1 at its centre)."""
    labels = np.where(labels > ball_label, 0, labels)
    classes = np.where(labels == ball_label, 2, (labels > 0).astype(np.int64)).astype(np.int64)
    boundary = skimage.segmentation.find_boundaries(labels, mode="inner") & (labels > 0)
    inside = (labels > 0) & ~boundary
    distance = scipy.ndimage.distance_transform_edt(inside)
    ids = np.unique(labels[labels > 0])
    if len(ids):
        peaks = scipy.ndimage.maximum(distance, labels, ids)
        lookup = np.zeros(int(labels.max()) + 1)
        lookup[0] = 1.0
        lookup[ids] = np.maximum(peaks, 1.0)
        distance = distance / lookup[labels]
    return classes, boundary.astype(np.float32), distance.astype(np.float32)


def working_size(height: int, width: int, min_side_px: int, shrink_side_px: int) -> tuple[int, int]:
    """(height, width) the network sees a photo at: enlarged so the short side reaches
    `min_side_px` (as torchvision's detectors resize to their `min_size`), shrunk so it is at
    most `shrink_side_px`, else native (0 turns either off). Training's `inference_scale`
    presents photos at this size too."""
    short = min(height, width)
    if shrink_side_px and short > shrink_side_px:
        factor = shrink_side_px / short
        return max(1, round(height * factor)), max(1, round(width * factor))
    if not min_side_px or short >= min_side_px:
        return height, width
    # a thin strip (or a large min side) would be enlarged to an enormous image: the
    # factor stops where the network's input reaches MAX_WORKING_PIXELS
    factor = min(min_side_px / short, np.sqrt(MAX_WORKING_PIXELS / (height * width)))
    if factor <= 1:
        return height, width
    return round(height * factor), round(width * factor)


def h_maxima_by_component(image: np.ndarray, h: float) -> np.ndarray:
    """skimage's h-maxima of a non-negative image, pixel for pixel, computed per 8-connected
    component of its positive pixels: the zero background between them caps every path at 0,
    so a component's maxima depend only on its own pixels (a component peaking below h has
    none, as in the whole-image call whenever any part of the image reaches h). Why by
    component: the reconstruction behind h-maxima sorts every pixel, background included,
    and took ~40% of a 1024 x 768 photo's segmentation; on the crops it costs half."""
    peaks = np.zeros(image.shape, bool)
    components, _ = scipy.ndimage.label(image > 0, structure=np.ones((3, 3)))
    for index, box in enumerate(scipy.ndimage.find_objects(components), start=1):
        own = components[box] == index
        crop = np.where(own, image[box], 0).astype(np.float32)
        if crop.max() < h:
            continue
        maxima = skimage.morphology.h_maxima(np.pad(crop, 1), h)[1:-1, 1:-1].astype(bool)
        peaks[box] |= maxima & own
    return peaks


def decode_instances(outputs: np.ndarray, config: UNetConfig) -> Instances:
    """Instances from the network's (OUTPUTS, H, W) logits: seeds at the distance's maxima
    (h-maxima: prominent by `seed_h`, whatever the network's distance scale), grown by
    watershed over the distance inside the foreground; neighbours the network saw no edge
    between joined (`merge_below_boundary`); class by the larger mean probability, score = mean
    foreground probability; instances under `min_area_px` pixels and rocks under `min_score` are
    dropped; the outlines left are smoothed (`smooth_px`), the rocks filled out to their convex
    hulls (`convex_fill`) and grown by `grow_px`."""
    logits = outputs[: len(CLASSES)]
    probabilities = np.exp(logits - logits.max(axis=0))
    probabilities /= probabilities.sum(axis=0)
    foreground_probability = 1.0 - probabilities[0]
    foreground = foreground_probability > config.foreground_threshold
    boundary = 1 / (1 + np.exp(-outputs[len(CLASSES)]))
    distance = (1 / (1 + np.exp(-outputs[len(CLASSES) + 1]))).astype(np.float32)
    if config.distance_smoothing_px > 0:
        distance = scipy.ndimage.gaussian_filter(distance, config.distance_smoothing_px)
    inside = foreground & (boundary <= config.boundary_threshold)
    # float32, not 8 bits: quantising makes plateaus that merge neighbouring seeds
    peaks = h_maxima_by_component(np.where(inside, distance, 0).astype(np.float32), config.seed_h) & inside
    seeds, _ = scipy.ndimage.label(peaks)
    elevation = -distance + np.float32(config.boundary_weight) * boundary.astype(np.float32) \
        if config.boundary_weight else -distance
    labels = skimage.segmentation.watershed(elevation, seeds, mask=foreground)
    if config.merge_below_boundary > 0:
        labels = merge_unseparated(labels, boundary, config.merge_below_boundary)
    ids = np.unique(labels[labels > 0])
    if not len(ids):
        return Instances(np.zeros(labels.shape, np.int32), np.zeros(0), np.zeros(0, np.int64))
    areas = scipy.ndimage.sum(np.ones_like(distance), labels, ids)
    scores = scipy.ndimage.mean(foreground_probability, labels, ids)
    ball_share = scipy.ndimage.mean(probabilities[2], labels, ids) / np.maximum(scores, 1e-6)
    classes = np.where(ball_share > 0.5, 2, 1).astype(np.int64)
    # the score floor is for rocks: a ball, the photo's scale, is kept however doubtful (the
    # ball detector checks its colour and roundness)
    keep = (areas >= config.min_area_px) & ((scores >= config.min_score) | (classes == 2))
    lookup = np.zeros(int(labels.max()) + 1, np.int32)
    lookup[ids[keep]] = np.arange(1, int(keep.sum()) + 1)
    labels, classes = lookup[labels], classes[keep]
    if config.smooth_px > 0:
        labels = smooth_outlines(labels, config.smooth_px)
    if config.convex_fill:
        labels = convex_fill_rocks(labels, classes == 1)
    if config.grow_px > 0:
        # a dilation by a disc, taken only where there is background: OpenCV's, because
        # skimage's expand_labels (a distance transform) took 0.13 s on a 1024 x 768 photo
        rock_labels = np.where(np.concatenate([[False], classes == 1])[labels], labels, 0).astype(np.float32)
        side = 2 * int(config.grow_px) + 1
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (side, side))
        labels = np.where(labels > 0, labels, cv2.dilate(rock_labels, disc).astype(np.int32))
    instances = Instances(labels.astype(np.int32), np.asarray(scores[keep], float), classes)
    if config.smooth_px > 0:
        # a sliver a pixel or two wide does not survive the blur: it goes with its score
        left = np.bincount(instances.labels.ravel(), minlength=instances.count + 1)[1:] > 0
        if not left.all():
            instances = instances.select(left)
    return instances


def fuse_for_inference(model: UNet) -> UNet:
    """Fold every batch norm into the convolution before it and store activations channels
    last: the same outputs (to float rounding), about a third faster on a CPU."""
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    model.eval()
    for module in model.modules():
        if isinstance(module, nn.Sequential):
            layers = list(module)
            for index in range(len(layers) - 1):
                if isinstance(layers[index], nn.Conv2d) and isinstance(layers[index + 1], nn.BatchNorm2d):
                    module[index] = fuse_conv_bn_eval(layers[index], layers[index + 1])
                    module[index + 1] = nn.Identity()
    return model.to(memory_format=torch.channels_last)


class OnnxRuntimeNetwork:
    """The fused U-Net exported to ONNX (in memory, any photo size) and run by ONNX Runtime:
    the same outputs as torch to float rounding (1e-5 on logits), about 1.4 times as fast on
    a 2-core CPU (0.30 against 0.43 s per 1024 x 768 photo; the mirrored second pass still
    takes the whole analysis over the 1 s budget, 1.07 s). Called like the torch module: a
    (1, 3, H, W) float tensor in, a (1, OUTPUTS, H, W) tensor out."""

    def __init__(self, model: UNet, *, threads: int | None = None):
        import io

        import onnxruntime

        buffer = io.BytesIO()
        example = torch.zeros(1, 3, 64, 64)
        sizes = {0: "batch", 2: "height", 3: "width"}
        # the TorchScript exporter (deprecated, still in the pinned torch): the torch.export one
        # needs onnxscript besides, for a plain convolutional network that both export alike
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            torch.onnx.export(model.float().eval(), example, buffer, input_names=["image"], output_names=["outputs"],
                              dynamic_axes={"image": sizes, "outputs": sizes}, opset_version=17, dynamo=False)
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = threads or torch.get_num_threads()
        options.inter_op_num_threads = 1
        options.execution_mode = onnxruntime.ExecutionMode.ORT_SEQUENTIAL
        options.log_severity_level = 3
        self.session = onnxruntime.InferenceSession(buffer.getvalue(), options, providers=["CPUExecutionProvider"])

    def __call__(self, image: torch.Tensor) -> torch.Tensor:
        (outputs,) = self.session.run(None, {"image": np.ascontiguousarray(image.cpu().numpy(), np.float32)})
        return torch.from_numpy(outputs)


def onnxruntime_available() -> bool:
    import importlib.util

    return all(importlib.util.find_spec(name) is not None for name in ("onnx", "onnxruntime"))


class UNetSegmenter:
    name = "unet"

    def __init__(self, weights, *, device: str | None = None, config: UNetConfig | None = None,
                 flip_average: bool = False, runtime: str = "auto"):
        """flip_average: the network also sees the photo mirrored left to right and its outputs
        (per-pixel logits, which mirror with the photo) are averaged with the plain pass. On
        validation (stage-7 weights, 1024 x 768) +0.7 / +0.3 points completeness / precision and
        +1.3 AP, for a second network pass (`tools/bench_seg2d.py`, 2 cores: 0.59 against 0.36 s
        per 1024 x 768 photo on one machine, 1.07 against 0.70 s on a slower one, over the 1 s
        budget there: off by default).
        Mirroring top to bottom as well was worse (the renderer's and a real camera's light and
        gravity have an up).

        runtime: `auto` runs the network with ONNX Runtime on a CPU when onnx and onnxruntime
        are installed (faster, `OnnxRuntimeNetwork`) and with torch otherwise or on CUDA;
        `torch` and `onnxruntime` force one (the latter on a CPU only)."""
        if runtime not in RUNTIMES:
            raise ValueError(f"runtime {runtime!r}: choose {', '.join(RUNTIMES)}")
        self.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        if runtime == "onnxruntime" and (self.device != "cpu" or not onnxruntime_available()):
            raise ValueError("runtime onnxruntime: needs the onnx and onnxruntime packages and a CPU device"
                             f" (device {self.device})")
        model, stored, self.metadata = load_unet(weights, device=self.device)
        self.model = fuse_for_inference(model)
        self.runtime = "onnxruntime" if self.device == "cpu" and (
            runtime == "onnxruntime" or (runtime == "auto" and onnxruntime_available())) else "torch"
        if self.runtime == "onnxruntime":
            self.model = OnnxRuntimeNetwork(self.model)
        self.config = config or stored
        self.flip_average = bool(flip_average)

    def working_size(self, height: int, width: int) -> tuple[int, int]:
        return working_size(height, width, self.config.min_side_px, self.config.shrink_side_px)

    @torch.inference_mode()
    def segment(self, rgb: np.ndarray) -> Instances:
        height, width = rgb.shape[:2]
        work_height, work_width = self.working_size(height, width)
        scaled = (work_height, work_width) != (height, width)
        shrunk = work_height < height
        if scaled:
            rgb = cv2.resize(rgb, (work_width, work_height), interpolation=cv2.INTER_AREA if shrunk else cv2.INTER_LINEAR)
        outputs = self._network_outputs(rgb)
        if self.flip_average:
            outputs = (outputs + self._network_outputs(rgb[:, ::-1])[:, :, ::-1]) / 2
        if scaled:
            # decoded at the photo's own pixels (better on validation than decoding at the working
            # size and shrinking the labels: boundaries keep the photo's resolution)
            # (enlarged back bilinearly: OpenCV's INTER_AREA magnifies like nearest neighbour)
            outputs = np.stack([cv2.resize(channel, (width, height),
                                           interpolation=cv2.INTER_LINEAR if shrunk else cv2.INTER_AREA)
                                for channel in outputs])
        return decode_instances(outputs, self.config)

    @torch.inference_mode()
    def _network_outputs(self, rgb: np.ndarray) -> np.ndarray:
        """(OUTPUTS, H, W) float32 of an (H, W, 3) uint8 photo: padded (reflect) to the
        network's multiple, run, cropped back."""
        height, width = rgb.shape[:2]
        multiple = 2 ** (len(self.config.widths) - 1)
        image = np.pad(rgb, ((0, -height % multiple), (0, -width % multiple), (0, 0)), mode="reflect")
        tensor = torch.from_numpy(np.ascontiguousarray(image).transpose(2, 0, 1)).float().div(255).to(self.device)
        outputs = self.model(tensor[None].contiguous(memory_format=torch.channels_last))
        return outputs[0, :, :height, :width].float().cpu().numpy()


def save_unet(path, model: UNet, config: UNetConfig, metadata: dict | None = None) -> None:
    state = half_state(model.state_dict())
    torch.save({"architecture": "unet", "config": asdict(config), "state_dict": state, "metadata": metadata or {}}, path)


def load_unet(path, *, device: str = "cpu") -> tuple[UNet, UNetConfig, dict]:
    checkpoint = read_saved_model(path, "unet", device=device)
    # decoding settings of older files are dropped (defaults apply); the widths must match
    known = {f.name for f in fields(UNetConfig)}
    settings = {k: v for k, v in checkpoint["config"].items() if k in known}
    config = UNetConfig(**{**settings, "widths": tuple(settings["widths"])})
    model = build_unet(config)
    model.load_state_dict(float_state(checkpoint["state_dict"]))
    return model.to(device).eval(), config, checkpoint.get("metadata", {})
