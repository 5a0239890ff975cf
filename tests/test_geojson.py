"""``rooms.geojson``: valid GeoJSON (the ``geojson`` library's checks plus RFC 7946 ring rules), in
map-frame metres: a map with a YAML origin lands where the origin says."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

geojson = pytest.importorskip("geojson")

from roomseg_jax import api  # noqa: E402

ORIGIN = (-12.3, 7.85)


def signed_area(ring) -> float:
    x, y = np.asarray(ring, float).T
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """Two rooms and a door at 2.5 cm in a map_server YAML with an origin; room 1 has a pillar (a hole)."""
    d = tmp_path_factory.mktemp("geo")
    img = np.zeros((124, 208), np.uint8)
    img[4:120, 4:204] = 254
    img[:, 102:106] = 0
    img[44:80, 102:106] = 254
    img[50:60, 40:50] = 0                                   # a pillar inside room 1
    cv2.imwrite(str(d / "m.pgm"), img)
    (d / "m.yaml").write_text(f"image: m.pgm\nresolution: 0.025\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, 0.0]\n")
    seg = api.segment(str(d / "m.yaml"), "distance")
    api.write(seg, d / "out")
    return seg, json.loads((d / "out" / "rooms.geojson").read_text()), img


def test_valid_geojson(result):
    _, fc, _ = result
    obj = geojson.loads(json.dumps(fc))
    assert obj.is_valid, obj.errors()
    kinds = sorted(f["properties"]["kind"] for f in fc["features"])
    assert kinds == ["door", "room", "room"]
    for f in fc["features"]:
        assert geojson.GeoJSON.to_instance(f["geometry"]).is_valid
        if f["geometry"]["type"] == "Polygon":
            outer, *holes = f["geometry"]["coordinates"]
            for ring in [outer, *holes]:
                assert len(ring) >= 4 and ring[0] == ring[-1]          # closed linear rings
            assert signed_area(outer) > 0 and all(signed_area(h) < 0 for h in holes)   # RFC 7946 winding
    ids = [f["id"] for f in fc["features"]]
    assert len(set(ids)) == len(ids)


def test_room_with_a_pillar_has_a_hole(result):
    _, fc, _ = result
    room1 = next(f for f in fc["features"] if f["properties"].get("room") == 1)
    assert len(room1["geometry"]["coordinates"]) == 2


def test_lands_at_the_yaml_origin(result):
    """Every coordinate lies in the map's extent from its origin, and room 1's polygon covers the left
    half: x from origin + 4 cells to the wall at 102 cells, y over rows 4..120 of 124."""
    seg, fc, img = result
    H, W = img.shape
    res = 0.025
    x0, y0 = ORIGIN
    for f in fc["features"]:
        coords = np.asarray(f["geometry"]["coordinates"][0] if f["geometry"]["type"] == "Polygon"
                            else f["geometry"]["coordinates"], float)
        assert (coords[:, 0] >= x0 - 1e-6).all() and (coords[:, 0] <= x0 + W * res + 1e-6).all()
        assert (coords[:, 1] >= y0 - 1e-6).all() and (coords[:, 1] <= y0 + H * res + 1e-6).all()
    room1 = np.asarray(next(f for f in fc["features"] if f["properties"].get("room") == 1)
                       ["geometry"]["coordinates"][0])
    assert room1[:, 0].min() == pytest.approx(x0 + 4 * res, abs=res)
    assert room1[:, 0].max() == pytest.approx(x0 + 102 * res, abs=2 * res)
    assert room1[:, 1].min() == pytest.approx(y0 + (H - 120) * res, abs=2 * res)
    assert room1[:, 1].max() == pytest.approx(y0 + (H - 4) * res, abs=2 * res)
    door = next(f for f in fc["features"] if f["properties"]["kind"] == "door")
    (xa, ya), (xb, yb) = door["geometry"]["coordinates"]
    assert sorted([ya, yb]) == pytest.approx([y0 + (H - 80) * res, y0 + (H - 44) * res], abs=3 * res)
    assert fc["map_frame"]["origin"] == list(ORIGIN)
