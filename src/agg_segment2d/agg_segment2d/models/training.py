"""Training of the stockpile Mask R-CNN on `agg sim images` datasets: random crops, flips
and photometric randomisation (brightness, contrast, saturation, hue, gamma, blur, noise)
so a model trained on renders meets real photos with less surprise. Seeded, resumable
from the checkpoint beside the output, progress shown, CUDA used when present."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from agg_segment2d.models.maskrcnn import MaskRCNNConfig, build_model, save_model

__all__ = ["StockpileDataset", "TrainConfig", "train"]

REFERENCE_LABELS = 1000       # the ball; 1001-1003 marker blocks (ignored)


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 24
    batch_size: int = 2
    learning_rate: float = 0.01
    momentum: float = 0.9
    weight_decay: float = 1e-4
    crop_px: int = 512
    min_instance_px: int = 20
    seed: int = 0
    limit_images: int | None = None


class StockpileDataset(torch.utils.data.Dataset):
    def __init__(self, folder: Path, config: TrainConfig):
        self.folder = Path(folder)
        coco = json.loads((self.folder / "annotations.json").read_text())
        self.images = coco["images"][: config.limit_images]
        self.config = config

    def __len__(self) -> int:
        return len(self.images)

    def __getitem__(self, index: int):
        rng = np.random.default_rng([self.config.seed, index, int(torch.initial_seed()) % 2**31])
        entry = self.images[index]
        rgb = cv2.cvtColor(cv2.imread(str(self.folder / entry["file_name"])), cv2.COLOR_BGR2RGB)
        labels = cv2.imread(str(self.folder / entry["file_name"].replace("images/", "instances/")), cv2.IMREAD_UNCHANGED)
        labels = labels.astype(np.int64)
        crop = min(self.config.crop_px, rgb.shape[0], rgb.shape[1])
        y = int(rng.integers(0, rgb.shape[0] - crop + 1))
        x = int(rng.integers(0, rgb.shape[1] - crop + 1))
        rgb, labels = rgb[y:y + crop, x:x + crop], labels[y:y + crop, x:x + crop]
        if rng.uniform() < 0.5:
            rgb, labels = rgb[:, ::-1], labels[:, ::-1]
        image = _photometric(rgb, rng)
        masks, classes, boxes = [], [], []
        for instance in np.unique(labels):
            if instance <= 0 or instance > REFERENCE_LABELS:
                continue
            mask = labels == instance
            if mask.sum() < self.config.min_instance_px:
                continue
            ys, xs = np.nonzero(mask)
            boxes.append([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
            masks.append(mask)
            classes.append(2 if instance == REFERENCE_LABELS else 1)
        target = {"boxes": torch.tensor(np.array(boxes, np.float32).reshape(-1, 4)),
                  "labels": torch.tensor(np.array(classes, np.int64)),
                  "masks": torch.tensor(np.array(masks, np.uint8).reshape(-1, crop, crop))}
        return torch.from_numpy(np.ascontiguousarray(image).transpose(2, 0, 1)).float() / 255.0, target


def _photometric(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    image = rgb.astype(np.float32) / 255.0
    image = image ** rng.uniform(0.7, 1.4)                                     # gamma
    image = image * rng.uniform(0.7, 1.3) + rng.uniform(-0.08, 0.08)          # brightness, contrast
    grey = image.mean(axis=2, keepdims=True)
    image = grey + (image - grey) * rng.uniform(0.5, 1.5)                      # saturation
    image = image * rng.uniform(0.9, 1.1, size=3)                              # white balance / hue cast
    if rng.uniform() < 0.3:
        image = cv2.GaussianBlur(image, (0, 0), rng.uniform(0.5, 1.5))
    image = image + rng.normal(0, rng.uniform(0, 0.03), image.shape)
    return (np.clip(image, 0, 1) * 255).astype(np.uint8)


def _collate(batch):
    return tuple(zip(*batch))


def train(dataset: Path, out: Path, config: TrainConfig = TrainConfig(), model_config: MaskRCNNConfig = MaskRCNNConfig(),
          *, progress: bool = True, log=print) -> dict:
    """Train, checkpointing every epoch to `<out>.ckpt` and resuming from it; the final
    weights go to `out` (float16) with how they were made."""
    from tqdm import tqdm

    out = Path(out)
    checkpoint_path = out.with_suffix(out.suffix + ".ckpt")
    device = "cuda" if torch.cuda.is_available() else "cpu"
    torch.manual_seed(config.seed)
    model = build_model(model_config, seed=config.seed).to(device)
    parameters = [p for p in model.parameters() if p.requires_grad]
    optimiser = torch.optim.SGD(parameters, lr=config.learning_rate, momentum=config.momentum,
                                weight_decay=config.weight_decay)
    schedule = torch.optim.lr_scheduler.MultiStepLR(optimiser, [int(config.epochs * 0.75)], 0.1)
    start_epoch, history = 0, []
    if checkpoint_path.is_file():
        state = torch.load(checkpoint_path, map_location=device, weights_only=False)
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        schedule.load_state_dict(state["schedule"])
        start_epoch, history = state["epoch"], state["history"]
        log(f"resuming from {checkpoint_path} after epoch {start_epoch}")
    data = StockpileDataset(dataset, config)
    generator = torch.Generator().manual_seed(config.seed)
    loader = torch.utils.data.DataLoader(data, batch_size=config.batch_size, shuffle=True, collate_fn=_collate,
                                         generator=generator)
    for epoch in range(start_epoch, config.epochs):
        torch.manual_seed(config.seed + epoch)
        model.train()
        started, losses = time.monotonic(), []
        for images, targets in tqdm(loader, desc=f"epoch {epoch + 1}/{config.epochs}", disable=not progress, unit="batch"):
            images = [i.to(device) for i in images]
            targets = [{k: v.to(device) for k, v in t.items()} for t in targets]
            loss = sum(model(images, targets).values())
            optimiser.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(parameters, 10.0)
            optimiser.step()
            losses.append(float(loss.detach()))
        schedule.step()
        history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)) if losses else float("nan"),
                        "seconds": time.monotonic() - started})
        torch.save({"model": model.state_dict(), "optimiser": optimiser.state_dict(), "schedule": schedule.state_dict(),
                    "epoch": epoch + 1, "history": history}, checkpoint_path)
        log(f"epoch {epoch + 1}: loss {history[-1]['loss']:.3f} ({history[-1]['seconds']:.0f} s, {device})")
    metadata = {"dataset": str(dataset), "train": asdict(config), "history": history, "device": device}
    save_model(out, model, model_config, metadata)
    return metadata
