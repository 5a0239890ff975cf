"""Compact door detectors in pure torch (no torchvision, nothing downloaded): paper Sec. III-A-2, Eq. 1.

Two heads share one small convolutional backbone:

* ``CenterNetDetector`` (the default, committed one): anchor-free, one Gaussian peak per door centre
  on a stride-8 heat map with 2 classes, plus log box size and sub-cell offset per cell
  (Zhou et al., "Objects as Points", 2019). Dense targets make it converge in minutes on a CPU.
  With ``levels=2`` a second heat map + box head on the stride-16 features takes the large boxes
  (scale-assigned as in FCOS, ``SCALE_SPLIT_PX``): a door seen through another door has nearly the
  same image centre as it, and one heat map cannot hold two peaks in one cell (measurements:
  docs/DECISIONS.md 3.3).
* ``SetDetector``: a DETR-style set predictor (learned queries, a 2-layer transformer decoder over
  the stride-16 features, Hungarian matching in ``detector.losses``), like the paper's DETR but small.
  Kept for the head comparison (``python -m detector.compare_heads``).

Images enter as ``uint8``-range floats ``[N, 3, h, w]`` (0..255); each model normalises them itself
with fixed per-channel statistics (the original had no input normalisation at all).
Classes: 0 = open door, 1 = closed door.
"""

from __future__ import annotations

import copy
import dataclasses

import torch
from torch import nn
from torch.nn import functional as F

NUM_CLASSES = 2
STRIDE = 8  # output stride of the CenterNet heat map, pixels per cell
STRIDE_LARGE = 16  # stride of the second level (``levels=2``)
SCALE_SPLIT_PX = 44.0  # levels=2: boxes with sqrt(w h) >= this (pixels) go to the stride-16 level;
                       # a split between the sizes of a door and the door seen through it

# Per-channel statistics of rendered indoor views, in 0..255 (fixed, not learned, part of the weights).
_PIXEL_MEAN = (128.0, 124.0, 118.0)
_PIXEL_STD = (58.0, 57.0, 57.0)


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """Architecture hyper-parameters, stored beside the weights so ``load`` rebuilds the same net."""

    kind: str = "centernet"        # "centernet" | "detr"
    box_head: str = "size"         # centernet: "size" (log w, h + offset at the centre cell) or
                                   # "ltrb" (log edge distances at every cell near the centre, GIoU; TTFNet)
    width: int = 32                # channels at stride 4; 1.5x at stride 8, 2x at stride 16
    levels: int = 1                # centernet: 1 = stride-8 head only; 2 = + a stride-16 head for large boxes
    num_queries: int = 10          # DETR only: number of set slots (the original used 10)
    decoder_layers: int = 2        # DETR only


def _conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class Backbone(nn.Module):
    """Input normalisation + 4 stride-2 stages: features at strides 8 and 16 (channels 1.5w, 2w).

    Light on purpose: 128x128 inference for 96 views must run at >= 150 images/s on 2 CPU cores.
    """

    def __init__(self, width: int):
        super().__init__()
        w = width
        self.register_buffer("mean", torch.tensor(_PIXEL_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(_PIXEL_STD).view(1, 3, 1, 1))
        self.stem = nn.Sequential(_conv_bn(3, w // 2, 2), _conv_bn(w // 2, w, 2))       # stride 4
        self.s8 = nn.Sequential(_conv_bn(w, 3 * w // 2, 2), _conv_bn(3 * w // 2, 3 * w // 2))  # stride 8
        self.s16 = nn.Sequential(_conv_bn(3 * w // 2, 2 * w, 2), _conv_bn(2 * w, 2 * w),
                                 _conv_bn(2 * w, 2 * w))                                  # stride 16
        self.out_channels = (3 * w // 2, 2 * w)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = (images - self.mean) / self.std
        f8 = self.s8(self.stem(x))
        return f8, self.s16(f8)


class CenterNetDetector(nn.Module):
    """Anchor-free head on a two-level top-down pyramid (stride 16 -> 8).

    forward(images float[N,3,h,w] in 0..255) -> dict with, on the stride-8 grid ``[N, *, h/8, w/8]``:
    ``heat`` logits (2 classes) and either ``ltrb`` (log distances in cells from the cell centre to
    the box's left, top, right, bottom edges) or ``size`` log(box w, h in cells) + ``offset``.
    With ``levels=2`` (ltrb only) also ``heat16`` / ``ltrb16`` on the stride-16 grid ``[N, *, h/16, w/16]``.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.backbone = Backbone(cfg.width)
        c8, c16 = self.backbone.out_channels
        self.lat8 = nn.Conv2d(c8, c16, 1)
        self.smooth8 = _conv_bn(c16, c8)
        self.heat = nn.Sequential(_conv_bn(c8, cfg.width), nn.Conv2d(cfg.width, NUM_CLASSES, 1))
        self.reg = nn.Sequential(_conv_bn(c8, cfg.width), nn.Conv2d(cfg.width, 4, 1))
        nn.init.constant_(self.heat[-1].bias, -2.19)  # prior 0.1 (focal-loss initialisation)
        if cfg.levels not in (1, 2):
            raise ValueError(f"levels must be 1 or 2, got {cfg.levels}")
        if cfg.levels == 2:
            if cfg.box_head != "ltrb":
                raise ValueError("levels=2 needs box_head='ltrb'")
            self.heat16 = nn.Sequential(_conv_bn(c16, cfg.width), nn.Conv2d(cfg.width, NUM_CLASSES, 1))
            self.reg16 = nn.Sequential(_conv_bn(c16, cfg.width), nn.Conv2d(cfg.width, 4, 1))
            nn.init.constant_(self.heat16[-1].bias, -2.19)

    def forward(self, images: torch.Tensor) -> dict[str, torch.Tensor]:
        f8, f16 = self.backbone(images)
        p8 = self.smooth8(self.lat8(f8) + F.interpolate(f16, scale_factor=2.0, mode="nearest"))
        reg = self.reg(p8)
        if self.cfg.box_head == "ltrb":
            out = {"heat": self.heat(p8), "ltrb": reg}
            if self.cfg.levels == 2:
                out.update(heat16=self.heat16(f16), ltrb16=self.reg16(f16))
            return out
        return {"heat": self.heat(p8), "size": reg[:, :2], "offset": torch.sigmoid(reg[:, 2:])}


class SetDetector(nn.Module):
    """DETR-style set predictor: Q learned queries attend to the stride-16 tokens.

    forward(images) -> ``logits`` [N, Q, 3] (open, closed, no-object) and ``boxes`` [N, Q, 4]
    (cx, cy, w, h) as fractions of the image size.
    """

    def __init__(self, cfg: ModelConfig, image_hw: tuple[int, int] = (128, 128)):
        super().__init__()
        d = 2 * cfg.width
        self.cfg = cfg
        self.backbone = Backbone(cfg.width)
        tokens = (image_hw[0] // 16) * (image_hw[1] // 16)
        self.pos = nn.Parameter(torch.randn(1, tokens, d) * 0.02)
        self.queries = nn.Parameter(torch.randn(1, cfg.num_queries, d) * 0.02)
        self.encoder = nn.TransformerEncoder(
            nn.TransformerEncoderLayer(d, 4, 2 * d, dropout=0.0, batch_first=True), 1)
        self.decoder = nn.TransformerDecoder(
            nn.TransformerDecoderLayer(d, 4, 2 * d, dropout=0.0, batch_first=True), cfg.decoder_layers)
        self.cls = nn.Linear(d, NUM_CLASSES + 1)
        self.box = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, 4))

    def forward(self, images: torch.Tensor) -> dict[str, torch.Tensor]:
        f16 = self.backbone(images)[1]
        tokens = f16.flatten(2).transpose(1, 2)
        if tokens.shape[1] != self.pos.shape[1]:
            raise ValueError(f"SetDetector was built for {self.pos.shape[1]} tokens, got {tokens.shape[1]}")
        memory = self.encoder(tokens + self.pos)
        q = self.decoder(self.queries.expand(images.shape[0], -1, -1), memory)
        return {"logits": self.cls(q), "boxes": torch.sigmoid(self.box(q))}


def build_model(cfg: ModelConfig, image_hw: tuple[int, int] = (128, 128)) -> nn.Module:
    """The detector named by ``cfg.kind``."""
    if cfg.kind == "centernet":
        return CenterNetDetector(cfg)
    if cfg.kind == "detr":
        return SetDetector(cfg, image_hw)
    raise ValueError(f"unknown detector kind {cfg.kind!r}: expected 'centernet' or 'detr'")


@torch.no_grad()
def fold_batchnorm(model: nn.Module) -> nn.Module:
    """An inference copy of ``model`` in eval mode: each ``BatchNorm2d`` right after a ``Conv2d`` in
    an ``nn.Sequential`` is folded into that convolution (``w' = w s``, ``b' = (b - mean) s + beta``
    with ``s = gamma / sqrt(var + eps)``) and replaced by an identity. The same function up to float
    rounding; one pass over each feature map less (figures: docs/DECISIONS.md 8.8).
    ``model`` itself is left as it is (its weights are what ``detector.save`` writes)."""
    model = copy.deepcopy(model).eval()
    for seq in model.modules():
        if not isinstance(seq, nn.Sequential):
            continue
        for i in range(len(seq) - 1):
            conv, bn = seq[i], seq[i + 1]
            if not (isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d)):
                continue
            scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
            conv.weight = nn.Parameter(conv.weight * scale.view(-1, 1, 1, 1))
            conv.bias = nn.Parameter((bias - bn.running_mean) * scale + bn.bias)
            seq[i + 1] = nn.Identity()
    return model


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
