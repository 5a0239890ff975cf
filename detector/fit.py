"""The training loop (shared by ``experiments.train_detector`` and the tests): AdamW, one-cycle LR, flip + colour jitter.

Deterministic for a seed: torch's generator drives initialisation, a seeded NumPy generator drives
batch order and augmentation.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from detector.losses import (centernet_loss, centernet_targets, ignore_mask, ltrb_loss, ltrb_targets,
                             pyramid_loss, pyramid_targets, set_loss, split_ignored)
from detector.model import ModelConfig, build_model


def mirror_boxes(boxes: list[np.ndarray], flip: np.ndarray, width: int) -> list[np.ndarray]:
    """Per image float32[k,4] xyxy boxes, mirrored left-right where ``flip`` bool[N] is set."""
    out = []
    for f, b in zip(flip, boxes):
        b = np.asarray(b, np.float32).reshape(-1, 4).copy()
        if f:
            b[:, [0, 2]] = width - b[:, [2, 0]]
        out.append(b)
    return out


def augment(images: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random horizontal flip and per-image brightness / contrast / colour gain of uint8[N,h,w,3].

    Returns the images and the flip mask bool[N] (mirror the boxes with :func:`mirror_boxes`)."""
    n = images.shape[0]
    x = images.astype(np.float32)
    flip = rng.random(n) < 0.5
    x[flip] = x[flip, :, ::-1]
    gain = rng.uniform(0.7, 1.3, (n, 1, 1, 1)) * rng.uniform(0.9, 1.1, (n, 1, 1, 3))
    bias = rng.uniform(-20, 20, (n, 1, 1, 1))
    mean = x.mean(axis=(1, 2, 3), keepdims=True)
    x = (x - mean) * gain + mean + bias
    return np.clip(x, 0, 255).astype(np.uint8), flip


def fit(images: np.ndarray, boxes: list[np.ndarray], labels: list[np.ndarray], cfg: ModelConfig,
        *, epochs: int, seed: int, batch: int = 32, lr: float = 3e-3, weight_decay: float = 1e-4,
        time_limit_s: float | None = None, ignore: list[np.ndarray] | None = None, log=print) -> torch.nn.Module:
    """Train a fresh ``cfg`` model on uint8[N,h,w,3] images; returns it in eval mode.

    ``ignore`` (per image bool[k], optional) marks boxes too small to judge: the CenterNet heads
    learn neither a peak nor background on them (the evaluation treats them as neutral too).

    ``time_limit_s`` stops early (at a batch boundary) so the training command keeps its budget;
    the LR schedule is planned for the full run, so a stop only loses the last epochs.
    """
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    hw = tuple(images.shape[1:3])
    model = build_model(cfg, hw)
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
    steps_per_epoch = max(len(images) // batch, 1)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=epochs * steps_per_epoch,
                                                pct_start=0.15)
    t0 = time.perf_counter()
    for epoch in range(epochs):
        order = rng.permutation(len(images))
        running = 0.0
        for s in range(steps_per_epoch):
            idx = order[s * batch:(s + 1) * batch]
            bx, lb, ib = split_ignored([boxes[i] for i in idx], [labels[i] for i in idx],
                                       None if ignore is None else [ignore[i] for i in idx])
            img, flip = augment(images[idx], rng)
            bx, ib = mirror_boxes(bx, flip, hw[1]), mirror_boxes(ib, flip, hw[1])
            x = torch.from_numpy(img).permute(0, 3, 1, 2).float()
            out = model(x)
            if cfg.kind == "centernet" and cfg.levels == 2:
                losses = pyramid_loss(out, pyramid_targets(bx, lb, ib, hw))
            elif cfg.kind == "centernet":
                tgt = (ltrb_targets if cfg.box_head == "ltrb" else centernet_targets)(bx, lb, hw)
                tgt["care"] = ignore_mask(ib, hw)
                losses = (ltrb_loss if cfg.box_head == "ltrb" else centernet_loss)(out, tgt)
            else:
                losses = set_loss(out, bx, lb, hw)
            opt.zero_grad(set_to_none=True)
            losses["loss"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            sched.step()
            running += float(losses["loss"].detach())
            if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
                log(f"[fit] time limit {time_limit_s:.0f}s reached in epoch {epoch + 1}/{epochs}")
                return model.eval()
        log(f"[fit] epoch {epoch + 1}/{epochs} loss {running / steps_per_epoch:.4f} "
            f"({time.perf_counter() - t0:.0f}s)")
    return model.eval()
