"""sha256 of a file, read in 1 MiB chunks: shipped weights (detector, learned policy) are checked
against their manifests with it, and a run folder's fingerprint hashes its map files. No jax, no
torch: the CLI's input checks use it before either loads."""

from __future__ import annotations

import hashlib


def sha256_file(path) -> str:
    """Hex sha256 of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
