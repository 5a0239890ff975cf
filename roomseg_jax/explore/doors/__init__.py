"""Door detection (paper Sec. III-A): the device half (``evidence``: detector call, jamb masks,
Eq. 2, ray candidates), the host half (``extraction``: fusion, pairing on the wall-only map,
filters, waypoints) and the door sources the runner asks each scan (``sources``)."""

from roomseg_jax.explore.doors.evidence import EvidenceParams, ScanEvidence, scan_evidence
from roomseg_jax.explore.doors.extraction import DoorParams, extract_doors
from roomseg_jax.explore.doors.sources import GroundTruthDoors, NoDoors, SceneDoors, make_door_source

__all__ = ["EvidenceParams", "ScanEvidence", "scan_evidence", "DoorParams", "extract_doors",
           "GroundTruthDoors", "NoDoors", "SceneDoors", "make_door_source"]
