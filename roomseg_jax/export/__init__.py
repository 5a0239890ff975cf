"""What a segmentation result is and what it writes: rooms and their boundaries (``record``), derived
from labels (``describe``), written as files (``writer``: labels, ``rooms.json``, ``topology.json``,
``rooms.geojson``, overlay), asked questions of (``query``), and an episode's event log (``events``).
Nothing here imports jax.
"""
