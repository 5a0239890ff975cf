"""Torch door detector (paper Sec. III-A-2, Eq. 1): model, rendered data set, training, inference.

Public API::

    det = detector.load()                 # default weights, sha256-verified against the manifest
    out = det.detect(images)              # images uint8[N, h, w, 3] -> list[Detections] (len N)
    out = detector.detect(images)         # the same with a cached default model

``Detections(boxes float32[k,4] xyxy pixels, scores float32[k], labels int64[k])``, labels
``0 = open door, 1 = closed door``. CPU, deterministic, one batched forward pass per call chunk.
``detect`` keeps detections with ``score >= min_score``; ``min_score=None`` uses the operating point
chosen on the validation scenes and stored in the manifest (``accept_score``).
This is the only package of the project that imports torch.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import torch

from detector.boxes import Detections, decode_centernet, decode_set
from detector.model import ModelConfig, build_model, fold_batchnorm
from roomseg_jax.checksums import sha256_file

__all__ = ["Detections", "DoorDetector", "WeightsError", "load", "detect", "DEFAULT_WEIGHTS",
           "OPEN", "CLOSED"]

OPEN, CLOSED = 0, 1
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "door_detector.pt"
MANIFEST_NAME = "manifest.json"
# another weights file in place of DEFAULT_WEIGHTS (its manifest beside it): lets `roomseg run` and the
# tests point the default load at a copy, e.g. a tampered one that must be refused
WEIGHTS_ENV = "ROOMSEG_DETECTOR_WEIGHTS"
FORMAT_VERSION = 1


class WeightsError(RuntimeError):
    """Missing, unverifiable or corrupt detector weights (the message names the file and the problem)."""


class DoorDetector:
    """A loaded detector in eval mode. Build it with ``detector.load``."""

    def __init__(self, model: torch.nn.Module, cfg: ModelConfig, image_hw: tuple[int, int],
                 accept_score: float = 0.5, max_dets: int = 16, chunk: int = 128, flip_test: bool = False,
                 door_score: float | None = None):
        self.model = model.eval()
        self._net = fold_batchnorm(model)   # what detect runs: the same network with BatchNorm folded in
        # the score from which a box counts as door evidence in a scan (``explore.doors.evidence``);
        # chosen on the validation scan sequences (``door_eval.choose_door_score``); None: accept_score
        self.door_score = None if door_score is None else float(door_score)
        self.flip_test = bool(flip_test)  # average the ltrb head over the image and its mirror
        self.cfg = cfg
        self.image_hw = tuple(image_hw)
        self.accept_score = float(accept_score)
        self.max_dets = max_dets
        self.chunk = chunk

    def _check(self, images) -> np.ndarray:
        images = np.asarray(images)
        if images.dtype != np.uint8:
            raise TypeError(f"detect: images must be uint8[N,h,w,3], got dtype {images.dtype}")
        if images.ndim != 4 or images.shape[-1] != 3:
            raise ValueError(f"detect: images must be uint8[N,h,w,3], got shape {images.shape}")
        if images.shape[1] % 16 or images.shape[2] % 16:
            raise ValueError(f"detect: image size must be a multiple of 16, got {images.shape[1:3]}")
        if self.cfg.kind == "detr" and tuple(images.shape[1:3]) != self.image_hw:
            raise ValueError(f"detect: this model expects {self.image_hw} images, got {images.shape[1:3]}")
        return images

    @torch.inference_mode()
    def raw(self, images: np.ndarray) -> dict[str, torch.Tensor]:
        """The network's outputs for uint8[N,h,w,3] images (one forward pass)."""
        x = torch.from_numpy(np.array(images, np.uint8)).permute(0, 3, 1, 2).float()  # a writable copy
        out = self._net(x)
        if self.flip_test and "ltrb" in out:
            # mirror test: a door seen mirrored is still a door; left and right edge distances swap
            m = self._net(x.flip(-1))
            out = {k: 0.5 * (v + (m[k].flip(-1)[:, [2, 1, 0, 3]] if k.startswith("ltrb") else m[k].flip(-1)))
                   for k, v in out.items()}
        return out

    def detect(self, images, min_score: float | None = None) -> list[Detections]:
        """uint8[N,h,w,3] -> N ``Detections`` with score >= ``min_score`` (default: ``accept_score``)."""
        images = self._check(images)
        thr = self.accept_score if min_score is None else float(min_score)
        hw = tuple(images.shape[1:3])
        out: list[Detections] = []
        for s in range(0, len(images), self.chunk):
            raw = self.raw(images[s:s + self.chunk])
            if self.cfg.kind == "centernet":
                out += decode_centernet(raw, self.max_dets, thr, hw)
            else:
                out += decode_set(raw, thr, hw)
        return out

    def __call__(self, images, min_score: float | None = None) -> list[Detections]:
        return self.detect(images, min_score)


def read_manifest(weights: Path) -> dict:
    """The manifest beside ``weights``; raises ``WeightsError`` when missing or unreadable."""
    path = weights.parent / MANIFEST_NAME
    if not path.is_file():
        raise WeightsError(f"detector manifest not found: {path} (expected beside {weights.name}); "
                           f"train with `python -m experiments.train_detector --seed 0`")
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise WeightsError(f"detector manifest {path} is not valid JSON: {e}") from e


def load(path: str | Path | None = None, verify: bool = True) -> DoorDetector:
    """Load a detector from ``path`` (default ``$ROOMSEG_DETECTOR_WEIGHTS``, else
    ``detector/weights/door_detector.pt``).

    With ``verify`` the file's sha256 must equal the manifest's ``sha256`` (manifest.json beside it).
    Raises ``WeightsError`` for a missing file, a checksum mismatch, or a file torch cannot read.
    """
    if path is None:
        path = os.environ.get(WEIGHTS_ENV) or DEFAULT_WEIGHTS
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"detector weights not found: {path}; "
                           f"train them with `python -m experiments.train_detector --seed 0`")
    manifest = read_manifest(path) if verify else {}
    if verify:
        got, expected = sha256_file(path), manifest.get("sha256")
        if got != expected:
            raise WeightsError(f"detector weights {path} fail verification: sha256 {got} != "
                               f"manifest {expected} ({path.parent / MANIFEST_NAME})")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(blob, dict) or blob.get("format") != FORMAT_VERSION:
            raise ValueError(f"expected a dict with format={FORMAT_VERSION}")
        cfg = ModelConfig(**blob["config"])
        image_hw = tuple(blob["image_hw"])
        model = build_model(cfg, image_hw)
        model.load_state_dict(blob["state_dict"])
    except Exception as e:  # torch raises many kinds of errors for a damaged file
        raise WeightsError(f"detector weights {path} are corrupt or incompatible: {e}") from e
    accept = manifest.get("accept_score", blob.get("accept_score", 0.5))
    return DoorDetector(model, cfg, image_hw, accept_score=accept, flip_test=manifest.get("flip_test", False),
                        door_score=manifest.get("door_score"))


def save(model: torch.nn.Module, cfg: ModelConfig, image_hw: tuple[int, int], path: Path,
         accept_score: float) -> str:
    """Write the weights file; returns its sha256 (for the manifest)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {"format": FORMAT_VERSION, "config": dataclasses.asdict(cfg), "image_hw": list(image_hw),
            "accept_score": float(accept_score),
            "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()}}
    torch.save(blob, path)
    return sha256_file(path)


def write_manifest(weights: Path, fields: dict) -> Path:
    """Write manifest.json beside ``weights`` with the file's sha256 and ``fields`` (seeds, metrics ...)."""
    manifest = {"weights_file": weights.name, "sha256": sha256_file(weights),
                "torch": torch.__version__, **fields}
    path = weights.parent / MANIFEST_NAME
    path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return path


_DEFAULT: DoorDetector | None = None


def detect(images, min_score: float | None = None) -> list[Detections]:
    """``DoorDetector.detect`` with the default weights, loaded (and verified) once per process."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load()
    return _DEFAULT.detect(images, min_score)
