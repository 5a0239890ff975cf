"""The one image reader of every command and loader (numpy + cv2 only, so the CLI can check its
inputs before jax is imported).

Why one reader: ``run`` once read maps with ``cv2.IMREAD_GRAYSCALE``, which shifts a 16-bit PNG down
by 8 bits (0..255 became 0: "no free pixel"), while ``segment`` read the same file fine. Rules:
8-bit images are taken as they are; a 16-bit image whose values all fit in 0..255 is taken as those
values, one that uses the 16-bit range is scaled by 255 / 65535; a PGM / PPM whose maxval is
neither 255 nor 65535 (a 10-bit map: 1023) is scaled by 255 / maxval; colour is converted to gray
(BGR weights of ``cv2.COLOR_BGR2GRAY``), an alpha channel is dropped. Other sample types (float,
32-bit) are refused. :func:`image_size` reads the size from the header (PNG, PGM / PPM / PBM) so a
caller can refuse a huge image before decoding it. :func:`ros_free` is the one rule that turns a ROS
map_server image into free cells (the input checks and ``sim.maps_io.load_ros`` both use it).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

__all__ = ["image_size", "read_gray", "read_colour", "check_file", "ros_free", "ROS_MODES", "ROS_FREE_THRESH", "ROS_OCCUPIED_THRESH", "netpbm_maxval"]

ROS_MODES = ("trinary", "scale", "raw")   # map_server's modes
ROS_FREE_THRESH = 0.196                   # map_server's default free_thresh
ROS_OCCUPIED_THRESH = 0.65                # map_server's default occupied_thresh


def check_file(path, what: str = "map", expected: str = "an image file") -> Path:
    """``path`` as a Path; FileNotFoundError / IsADirectoryError naming ``what`` otherwise."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{what} {path}: is a folder, expected {expected}")
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path}: file not found")
    return path


def _netpbm_header(head: bytes, n: int) -> list[int] | None:
    """The first ``n`` numbers of a Netpbm header (width, height[, maxval]), comments skipped; None
    for another format or a damaged header."""
    if not (len(head) >= 2 and head[:1] == b"P" and head[1:2] in b"123456"):
        return None
    tokens, i = [], 2
    text = head.decode("latin-1")
    while len(tokens) < n and i < len(text):
        if text[i] == "#":
            i = text.find("\n", i)
            if i < 0:
                return None
        elif text[i].isspace():
            i += 1
        else:
            j = i
            while j < len(text) and not text[j].isspace() and text[j] != "#":
                j += 1
            tokens.append(text[i:j])
            i = j
    if len(tokens) == n and all(t.isdigit() for t in tokens):
        return [int(t) for t in tokens]
    return None


def netpbm_maxval(path) -> int | None:
    """The maxval of a PGM / PPM header (the value that means white), None for other files (PBM has
    none). cv2 returns the samples as stored, so a 10-bit PGM (maxval 1023) must be scaled by it."""
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError:
        return None
    if head[1:2] in (b"1", b"4"):
        return None
    tokens = _netpbm_header(head, 3)
    return tokens[2] if tokens is not None else None


def _to_uint8(img: np.ndarray, path: Path, what: str) -> np.ndarray:
    """8-bit samples of ``img`` (the module's rules; a Netpbm maxval other than 255 / 65535 scales
    its samples to 0..255, as map_server's image loader reads them)."""
    maxval = netpbm_maxval(path)
    if maxval is not None and maxval not in (255, 65535) and img.dtype in (np.uint8, np.uint16):
        if maxval < 1:
            raise ValueError(f"{what} {path}: PGM / PPM maxval {maxval}; expected 1..65535")
        return np.round(np.minimum(img, maxval).astype(np.float64) * (255.0 / maxval)).astype(np.uint8)
    if img.dtype == np.uint16:
        if int(img.max(initial=0)) <= 255:
            return img.astype(np.uint8)
        return np.round(img.astype(np.float64) * (255.0 / 65535.0)).astype(np.uint8)
    if img.dtype != np.uint8:
        raise ValueError(f"{what} {path}: {img.dtype} samples; expected an 8- or 16-bit image")
    return img


def image_size(path) -> tuple[int, int] | None:
    """(height, width) from a PNG or Netpbm header without decoding; None where the format has no
    header this function knows (the caller then decodes) or the header is damaged."""
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError:
        return None
    if head[:8] == b"\x89PNG\r\n\x1a\n" and len(head) >= 24 and head[12:16] == b"IHDR":
        w, h = struct.unpack(">II", head[16:24])
        return int(h), int(w)
    tokens = _netpbm_header(head, 2)
    if tokens is not None:
        return tokens[1], tokens[0]
    return None


def _decode(path: Path, what: str, flags: int) -> np.ndarray:
    import cv2
    data = np.fromfile(path, np.uint8)
    img = cv2.imdecode(data, flags) if data.size else None
    if img is None:
        raise ValueError(f"{what} {path}: not a readable image (PNG / PGM expected)")
    return img


def read_gray(path, what: str = "map") -> np.ndarray:
    """uint8[H, W] gray image (the module's rules). FileNotFoundError / IsADirectoryError for a
    missing path or a folder, ValueError for a file that is not an image of a supported sample type;
    every message starts with ``what`` and the path."""
    import cv2
    path = check_file(path, what)
    img = _decode(path, what, cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        channels = img.shape[2]
        if channels == 1:
            img = img[..., 0]
        elif channels == 2:                         # gray + alpha
            img = img[..., 0]
        else:
            img = cv2.cvtColor(np.ascontiguousarray(img[..., :3]), cv2.COLOR_BGR2GRAY)
    return _to_uint8(img, path, what)


def read_colour(path, what: str = "ground truth") -> np.ndarray:
    """uint8[H, W, 3] BGR image (a colour-per-room ground truth); 16-bit is reduced as in
    :func:`read_gray`, gray is expanded to three channels."""
    import cv2
    path = check_file(path, what)
    img = _decode(path, what, cv2.IMREAD_UNCHANGED)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    elif img.shape[2] == 1 or img.shape[2] == 2:
        img = np.repeat(img[..., :1], 3, axis=2)
    else:
        img = np.ascontiguousarray(img[..., :3])
    return _to_uint8(img, path, what)


def ros_free(img: np.ndarray, meta) -> np.ndarray:
    """bool[H, W]: the free cells of a ROS map_server image ``img`` uint8[H, W] under its YAML fields
    ``meta`` (a mapping; ``mode`` one of :data:`ROS_MODES`, default trinary, checked by the caller).

    trinary / scale: occupancy probability p = (255 - v) / 255 (v / 255 with ``negate: 1``); as
    map_server's image loader decides, a cell with p > ``occupied_thresh`` is occupied (tested first,
    so it wins where the thresholds overlap), else free where p < ``free_thresh``; raw: the value v is
    the occupancy in percent, free where v < 100 x ``free_thresh``. Occupied and unknown cells are
    both walls."""
    free_thresh = float(meta.get("free_thresh", ROS_FREE_THRESH))
    if str(meta.get("mode", "trinary")) == "raw":
        return img.astype(np.float64) < free_thresh * 100.0
    occupied_thresh = float(meta.get("occupied_thresh", ROS_OCCUPIED_THRESH))
    prob = img / 255.0 if int(meta.get("negate", 0)) else (255.0 - img) / 255.0
    return (prob < free_thresh) & ~(prob > occupied_thresh)
