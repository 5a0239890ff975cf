"""Where the real building maps live: never shipped with the package, found beside the checkout.

Search order: the directory named by ``ROOMSEG_DATA`` (holding ``ipa_maps/`` or being it), then
``../shared/data`` beside the project root.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "ROOMSEG_DATA"
_PROJECT_ROOT = Path(__file__).resolve().parent.parent


def ipa_maps_dir() -> Path | None:
    """Directory of the ipa-style maps (``NAME.png``, ``NAME_furnitures.png``, ``NAME_gt_segmentation.png``), or None."""
    candidates = []
    if os.environ.get(ENV_VAR):
        root = Path(os.environ[ENV_VAR]).expanduser()
        candidates += [root / "ipa_maps", root]
    candidates.append(_PROJECT_ROOT.parent / "shared" / "data" / "ipa_maps")
    for c in candidates:
        if (c / "lab_ipa.png").is_file():
            return c
    return None


def missing_message() -> str:
    return (f"real maps not found: set {ENV_VAR} to a folder holding ipa_maps/ "
            f"or place shared/data beside the checkout ({_PROJECT_ROOT.parent / 'shared' / 'data'})")
