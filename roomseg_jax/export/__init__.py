"""What a segmentation result is and what it writes: rooms and their boundaries (``record``), derived
from labels (``describe``), written as files (``writer``: labels, ``rooms.json``, ``topology.json``,
``rooms.geojson``, overlay), asked questions of (``query``), and an episode's event log (``events``).
Importing these modules imports no jax (the
query command stays fast); ``writer.write_result`` loads ``explore.run.outputs`` for the label files when
it runs.
"""
