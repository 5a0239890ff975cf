"""Minimum room area (``explore.rooms.small_rooms``): specks merge into the neighbour they share the longest
border with, or drop to 0; rooms above the threshold stay; ``runner.min_room_m2=0`` keeps everything."""

import json

import networkx as nx
import numpy as np
import pytest

from roomseg_jax.config import Config
from roomseg_jax.explore.run.outputs import topology_json
from roomseg_jax.explore.rooms.small_rooms import border_lengths, merge_small_rooms
from roomseg_jax.explore.types import MapFrame

CELL = 0.05   # m per cell: 1 m2 = 400 cells


def plan():
    """Rooms 1 (left, 40 x 30 cells = 3 m2) and 2 (right, 40 x 30), a speck 5 (4 x 8 = 0.08 m2) on their
    shared edge, 2 columns in room 1 and 6 in room 2 (border 8 with room 1, 16 with room 2), a small
    room 7 (20 x 30 = 1.5 m2) below room 2, and an isolated speck 9 far from everything."""
    lab = np.zeros((80, 100), np.int32)
    lab[0:40, 0:30] = 1
    lab[0:40, 30:60] = 2
    lab[40:60, 30:60] = 7
    lab[10:14, 28:36] = 5
    lab[70:73, 90:93] = 9
    return lab


def test_border_lengths_count_shared_edges():
    lab = plan()
    b = border_lengths(lab, lab == 5)
    assert b == {1: 8, 2: 16}


def test_speck_merges_into_longest_border_neighbour_and_isolated_speck_drops():
    lab = plan()
    out = merge_small_rooms(lab, 1.0, CELL)
    assert out.dtype == np.int32 and out.shape == lab.shape
    assert (out[lab == 5] == 2).all()                  # the longer border is room 2's
    assert (out[lab == 9] == 0).all()                  # no room near: dropped
    assert set(np.unique(out)) <= set(np.unique(lab))  # no new ids
    assert 5 not in out and 9 not in out
    np.testing.assert_array_equal(out[lab == 1], 1)
    np.testing.assert_array_equal(out[lab == 7], 7)    # 1.5 m2 > 1 m2: kept


def test_threshold_decides_and_zero_keeps_everything():
    lab = plan()
    assert 7 not in merge_small_rooms(lab, 2.0, CELL)  # 1.5 m2 < 2 m2: merged
    assert (merge_small_rooms(lab, 2.0, CELL)[lab == 7] == 2).all()
    np.testing.assert_array_equal(merge_small_rooms(lab, 0.0, CELL), lab)
    with pytest.raises(ValueError, match="min_room_m2"):
        merge_small_rooms(lab, -1.0, CELL)


def test_speck_beside_speck_ends_in_the_room_they_touch():
    lab = np.zeros((40, 40), np.int32)
    lab[:, :30] = 3
    lab[10:14, 30:34] = 4       # touches room 3
    lab[10:14, 34:38] = 6       # touches only speck 4
    out = merge_small_rooms(lab, 1.0, CELL)
    assert set(np.unique(out)) == {0, 3} and (out[lab > 0] == 3).all()


def test_speck_across_a_thin_wall_takes_the_room_within_reach():
    lab = np.zeros((40, 60), np.int32)
    lab[:, :30] = 1
    lab[10:15, 32:36] = 2       # two unlabelled columns (a wall) between it and room 1
    out = merge_small_rooms(lab, 1.0, CELL, reach_cells=3)
    assert (out[lab == 2] == 1).all()
    assert (merge_small_rooms(lab, 1.0, CELL, reach_cells=1)[lab == 2] == 0).all()


class _Topo:
    """The two parts of ``TopologyMap`` that ``mark_merged`` / ``topology_json`` read."""

    def __init__(self, labels_of_nodes):
        self.graph = nx.MultiDiGraph()
        for n, lab in labels_of_nodes.items():
            self.graph.add_node(n, label=lab, status="explored", seed=np.zeros(2), region=None)
        self.doors = {}

    def to_json(self, to_xy):
        g = nx.MultiDiGraph()
        for n, d in self.graph.nodes(data=True):
            g.add_node(n, status=d["status"])
        return nx.node_link_data(g, edges="links")


def test_merged_nodes_are_marked_in_topology_json():
    lab = plan()
    topo = _Topo({0: 1, 1: 2, 2: 5, 3: 7, 4: 9})
    out = merge_small_rooms(lab, 1.0, CELL, topo=topo)
    nodes = topo.graph.nodes
    assert nodes[2]["label"] is None and nodes[2]["merged_into"] == 2
    assert nodes[4]["label"] is None and nodes[4]["merged_into"] == 0
    assert nodes[1]["label"] == 2 and "merged_into" not in nodes[1]
    data = json.loads(json.dumps(topology_json(topo, MapFrame(*lab.shape))))
    marks = {n["id"]: n.get("merged_into") for n in data["nodes"]}
    assert marks == {0: None, 1: None, 2: 2, 3: None, 4: 0}
    assert 5 not in out


def test_config_key():
    cfg = Config().replace({"runner.min_room_m2": 0})
    assert cfg.runner.min_room_m2 == 0 and Config().runner.min_room_m2 == 1.0
    assert Config().replace({"min_room_m2": 2.5}).runner.min_room_m2 == 2.5
