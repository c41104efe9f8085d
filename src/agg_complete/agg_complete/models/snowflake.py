"""SnowflakeNet (Xiang et al. 2021) for completing partial rock clouds, as the seed uses it
(ch. 9): a feature extractor of PointNet++ set abstraction and point-transformer layers
(FPS down to 512 points first) to a shape code; a seed generator (1D transposed
convolution, 256 seeds) whose seeds merged with the input are resampled by FPS to 512;
snowflake point deconvolutions (SPD) with skip transformers that split every point into
`up_factors` children, (1, 4, 8) in the seed up to 16,384 points; L1 Chamfer loss on every
stage. Layer sizes follow the authors' PCN configuration; `SnowflakeConfig` makes them
smaller for the CPU. Written in plain torch: no maintained package ships SnowflakeNet,
and its CUDA extensions (pointnet2_ops) do not build here. FPS is fpsample's (through
agg_core.pointsampling); neighbours are torch's cdist + topk, exact at these sizes.

Clouds go in and come out normalised (`normalise_partial`): centred on the partial
cloud's centroid and divided by its largest distance from it, so a 5 cm and a 50 cm rock
look alike to the network.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
import torch
from agg_core.pointsampling import farthest_point_indices
from agg_core.training import float_state, half_state, read_saved_model
from torch import nn

__all__ = [
    "CPU_CONFIG",
    "PRESETS",
    "SnowflakeConfig",
    "SnowflakeNet",
    "chamfer_l1",
    "denormalise",
    "fps_gather",
    "load_snowflake",
    "normalise_partial",
    "save_snowflake",
]


@dataclass(frozen=True)
class SnowflakeConfig:
    input_points: int = 2048            # partial clouds are resampled to this many points
    encoder_points: tuple[int, int] = (512, 128)   # set abstraction centres (seed: FPS to 512 first)
    neighbours: int = 16                # kNN of grouping and attention
    shape_code: int = 512               # global feature size C
    seeds: int = 256                    # seed generator output
    coarse_points: int = 512            # seeds + input resampled by FPS (P0)
    up_factors: tuple[int, ...] = (1, 4, 8)   # SPD splits: P1 .. Pn
    transformer_dim: int = 64
    attention_multiplier: int = 4       # hidden width of the attention MLP / transformer_dim
    width: int = 128                    # SPD feature width

    @property
    def output_points(self) -> int:
        return self.coarse_points * int(np.prod(self.up_factors))


# The committed weights' size: 2,048 output points (512 would not carry a rock's edges; 16,384
# costs 8x more CPU time per rock and changes the measured indices by well under 1%).
CPU_CONFIG = SnowflakeConfig(seeds=128, coarse_points=256, up_factors=(1, 2, 4), shape_code=256, transformer_dim=32,
                             attention_multiplier=2, width=64)
PRESETS = {"seed": SnowflakeConfig(), "cpu": CPU_CONFIG}


def knn_indices(query: torch.Tensor, reference: torch.Tensor, k: int) -> torch.Tensor:
    """(B, Nq, k) indices of each query point's k nearest reference points; positions (B, N, 3)."""
    return torch.cdist(query, reference).topk(min(k, reference.shape[1]), dim=-1, largest=False).indices


def group(features: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """features (B, C, N), index (B, M, k) -> (B, C, M, k)."""
    b, c, _ = features.shape
    _, m, k = index.shape
    flat = index.reshape(b, 1, m * k).expand(b, c, m * k)
    return features.gather(2, flat).reshape(b, c, m, k)


def fps_gather(points: torch.Tensor, count: int) -> torch.Tensor:
    """(B, N, 3) -> (B, count, 3) by farthest point sampling of each cloud (indices do not
    need gradients; the gathered coordinates keep theirs)."""
    index = np.stack([farthest_point_indices(cloud, count) for cloud in points.detach().cpu().numpy()])
    index = torch.as_tensor(index, device=points.device)
    return points.gather(1, index[..., None].expand(-1, -1, 3))


def mlp_conv(sizes: list[int], *, dims: int = 1, last_activation: bool = False) -> nn.Sequential:
    conv = nn.Conv1d if dims == 1 else nn.Conv2d
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(conv(sizes[i], sizes[i + 1], 1))
        if i < len(sizes) - 2 or last_activation:
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class ResidualMLP(nn.Module):
    """SnowflakeNet's MLP_Res: two 1x1 convolutions with a projected shortcut."""

    def __init__(self, inputs: int, hidden: int, outputs: int):
        super().__init__()
        self.conv_1 = nn.Conv1d(inputs, hidden, 1)
        self.conv_2 = nn.Conv1d(hidden, outputs, 1)
        self.shortcut = nn.Conv1d(inputs, outputs, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv_2(torch.relu(self.conv_1(x))) + self.shortcut(x)


class SetAbstraction(nn.Module):
    """PointNet++ set abstraction with kNN grouping (centres by FPS), or group-all."""

    def __init__(self, centres: int | None, neighbours: int, inputs: int, sizes: list[int]):
        super().__init__()
        self.centres, self.neighbours = centres, neighbours
        self.mlp = mlp_conv([inputs + 3, *sizes], dims=2, last_activation=False)

    def forward(self, xyz: torch.Tensor, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """xyz (B, N, 3), features (B, C, N) -> centres (B, M, 3), features (B, C', M)."""
        if self.centres is None:
            grouped = torch.cat([xyz.transpose(1, 2), features], dim=1).unsqueeze(-1)   # (B, 3+C, N, 1)
            return xyz.mean(dim=1, keepdim=True), self.mlp(grouped).max(dim=2).values
        centres = fps_gather(xyz, self.centres)
        index = knn_indices(centres, xyz, self.neighbours)
        relative = group(xyz.transpose(1, 2), index) - centres.transpose(1, 2).unsqueeze(-1)
        grouped = torch.cat([relative, group(features, index)], dim=1)
        return centres, self.mlp(grouped).max(dim=-1).values


class PointTransformer(nn.Module):
    """Vector attention over kNN neighbourhoods with relative position encoding (Zhao et al.),
    the encoder's transformer; with separate key and query inputs it is the SPD's skip
    transformer (Q from the current points, K the previous step's displacement features)."""

    def __init__(self, channels: int, dim: int, neighbours: int, *, skip: bool = False, hidden_multiplier: int = 4):
        super().__init__()
        self.neighbours, self.skip = neighbours, skip
        if skip:
            self.value_mlp = ResidualMLP(2 * channels, channels, channels)
        self.key = nn.Conv1d(channels, dim, 1)
        self.query = nn.Conv1d(channels, dim, 1)
        self.value = nn.Conv1d(channels, dim, 1)
        self.position = nn.Sequential(nn.Conv2d(3, 64, 1), nn.BatchNorm2d(64), nn.ReLU(inplace=True), nn.Conv2d(64, dim, 1))
        self.attention = nn.Sequential(nn.Conv2d(dim, dim * hidden_multiplier, 1), nn.BatchNorm2d(dim * hidden_multiplier),
                                       nn.ReLU(inplace=True), nn.Conv2d(dim * hidden_multiplier, dim, 1))
        self.end = nn.Conv1d(dim, channels, 1)

    def forward(self, xyz: torch.Tensor, features: torch.Tensor, query: torch.Tensor | None = None) -> torch.Tensor:
        """xyz (B, N, 3); features (B, C, N) (the key in skip mode); query (B, C, N) in skip mode."""
        if self.skip:
            value_in = self.value_mlp(torch.cat([features, query], dim=1))
            key_in, query_in = features, query
        else:
            value_in = key_in = query_in = features
        identity = value_in
        index = knn_indices(xyz, xyz, self.neighbours)
        key = group(self.key(key_in), index)
        query = self.query(query_in)
        value = group(self.value(value_in), index)
        position = xyz.transpose(1, 2)
        relative = position.unsqueeze(-1) - group(position, index)
        encoding = self.position(relative)
        weights = torch.softmax(self.attention(query.unsqueeze(-1) - key + encoding), dim=-1)
        aggregated = (weights * (value + encoding)).sum(dim=-1)
        return self.end(aggregated) + identity


class FeatureExtractor(nn.Module):
    def __init__(self, config: SnowflakeConfig):
        super().__init__()
        first, second = config.encoder_points
        k, dim = config.neighbours, config.transformer_dim
        self.sa_1 = SetAbstraction(first, k, 3, [64, 128])
        self.transformer_1 = PointTransformer(128, dim, k, hidden_multiplier=config.attention_multiplier)
        self.sa_2 = SetAbstraction(second, k, 128, [128, 256])
        self.transformer_2 = PointTransformer(256, dim, k, hidden_multiplier=config.attention_multiplier)
        self.sa_3 = SetAbstraction(None, k, 256, [512, config.shape_code])

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) -> shape code (B, C, 1)."""
        centres, features = self.sa_1(xyz, xyz.transpose(1, 2))
        features = self.transformer_1(centres, features)
        centres, features = self.sa_2(centres, features)
        features = self.transformer_2(centres, features)
        return self.sa_3(centres, features)[1]


class SeedGenerator(nn.Module):
    def __init__(self, config: SnowflakeConfig):
        super().__init__()
        code, width = config.shape_code, config.width
        self.split = nn.ConvTranspose1d(code, width, config.seeds, bias=True)
        self.mlp_1 = ResidualMLP(code + width, width, width)
        self.mlp_2 = ResidualMLP(width, 64, width)
        self.mlp_3 = ResidualMLP(code + width, width, width)
        self.to_xyz = mlp_conv([width, 64, 3])

    def forward(self, code: torch.Tensor) -> torch.Tensor:
        """(B, C, 1) -> seeds (B, seeds, 3)."""
        x = self.split(code)
        repeated = code.expand(-1, -1, x.shape[2])
        x = self.mlp_1(torch.cat([x, repeated], dim=1))
        x = self.mlp_2(x)
        x = self.mlp_3(torch.cat([x, repeated], dim=1))
        return self.to_xyz(x).transpose(1, 2)


class SnowflakeDeconvolution(nn.Module):
    """SPD: every parent point split into `up_factor` children displaced by learned offsets;
    the displacement features K travel to the next SPD through its skip transformer."""

    def __init__(self, config: SnowflakeConfig, up_factor: int, step: int):
        super().__init__()
        width, code = config.width, config.shape_code
        self.up_factor, self.step = up_factor, step
        self.mlp_1 = mlp_conv([3, 64, width])
        self.mlp_2 = mlp_conv([2 * width + code, 256, width])
        self.skip_transformer = PointTransformer(width, config.transformer_dim, config.neighbours, skip=True,
                                                 hidden_multiplier=config.attention_multiplier)
        self.mlp_split = mlp_conv([width, 64, 32])
        self.split = nn.ConvTranspose1d(32, width, up_factor, up_factor, bias=False)
        self.mlp_delta_feature = ResidualMLP(2 * width, width, width)
        self.mlp_delta = mlp_conv([width, 64, 3])

    def forward(self, points: torch.Tensor, code: torch.Tensor, previous_k: torch.Tensor | None):
        """points (B, N, 3) -> children (B, N * up, 3) and their displacement features."""
        xyz = points.transpose(1, 2)
        features = self.mlp_1(xyz)
        n = features.shape[2]
        features = torch.cat([features, features.max(dim=2, keepdim=True).values.expand(-1, -1, n),
                              code.expand(-1, -1, n)], dim=1)
        query = self.mlp_2(features)
        h = self.skip_transformer(points, query if previous_k is None else previous_k, query)
        children = self.split(self.mlp_split(h))
        h_up = torch.repeat_interleave(h, self.up_factor, dim=2)
        k = self.mlp_delta_feature(torch.cat([children, h_up], dim=1))
        # the authors divide by radius ** step (radius 1 for PCN); radius 2 here bounds each
        # later split to half the previous one, in the normalised frame (largest radius 1)
        delta = torch.tanh(self.mlp_delta(torch.relu(k))) / (2.0 ** self.step)
        return (torch.repeat_interleave(xyz, self.up_factor, dim=2) + delta).transpose(1, 2), k


class SnowflakeNet(nn.Module):
    def __init__(self, config: SnowflakeConfig = SnowflakeConfig()):
        super().__init__()
        self.config = config
        self.encoder = FeatureExtractor(config)
        self.seed_generator = SeedGenerator(config)
        self.decoders = nn.ModuleList(SnowflakeDeconvolution(config, factor, step)
                                      for step, factor in enumerate(config.up_factors))

    def forward(self, partial: torch.Tensor) -> list[torch.Tensor]:
        """partial (B, N, 3), normalised -> [seeds, P1, ..., Pn] (the last is the completion)."""
        code = self.encoder(partial)
        seeds = self.seed_generator(code)
        points = fps_gather(torch.cat([seeds, partial], dim=1), self.config.coarse_points)
        stages, k = [seeds], None
        for decoder in self.decoders:
            points, k = decoder(points, code, k)
            stages.append(points)
        return stages


def chamfer_l1(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Per-cloud L1 Chamfer distance (the completion literature's CD-L1): the mean of the
    nearest-neighbour distances both ways, halved. a (B, N, 3), b (B, M, 3) -> (B,)."""
    d = torch.cdist(a, b)
    return (d.min(dim=2).values.mean(dim=1) + d.min(dim=1).values.mean(dim=1)) / 2


def normalise_partial(partial: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(normalised points, centre, scale): centred on the centroid, largest radius 1."""
    partial = np.asarray(partial, np.float64).reshape(-1, 3)
    centre = partial.mean(axis=0)
    scale = float(np.linalg.norm(partial - centre, axis=1).max()) if len(partial) else 0.0
    scale = scale if scale > 0 else 1.0
    return ((partial - centre) / scale).astype(np.float32), centre, scale


def denormalise(points: np.ndarray, centre: np.ndarray, scale: float) -> np.ndarray:
    return np.asarray(points, np.float64) * scale + centre


def save_snowflake(path, model: SnowflakeNet, metadata: dict | None = None) -> None:
    state = half_state(model.state_dict())
    torch.save({"architecture": "snowflakenet", "config": asdict(model.config), "state_dict": state,
                "metadata": metadata or {}}, path)


def load_snowflake(path, *, device: str = "cpu") -> tuple[SnowflakeNet, dict]:
    saved = read_saved_model(path, "snowflakenet", device=device)
    known = {f.name for f in fields(SnowflakeConfig)}
    config = SnowflakeConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in saved["config"].items() if k in known})
    model = SnowflakeNet(config)
    model.load_state_dict(float_state(saved["state_dict"]))
    return model.to(device).eval(), saved.get("metadata", {})
