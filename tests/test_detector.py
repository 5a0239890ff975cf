"""Door detector: API, weights verification, decoding / NMS / AP, and that training learns (toy data)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import detector
from detector.boxes import Detections, average_precision, nms
from detector.fit import fit
from detector.model import ModelConfig, build_model
from detector.toy import toy_views
from roomseg_jax.kernels.camera import CameraIntrinsics


@pytest.fixture(scope="module")
def toy_model():
    """A tiny CenterNet (dense ltrb box head) trained for a few seconds on drawn rectangles (64 x 64)."""
    torch.set_num_threads(2)
    cfg = ModelConfig(width=16, box_head="ltrb")
    model = fit(*toy_views(240, seed=0), cfg, epochs=6, seed=0, batch=24, log=lambda *_: None)
    return detector.DoorDetector(model, cfg, (64, 64), accept_score=0.3)


def test_training_learns_toy_doors(toy_model):
    images, boxes, labels = toy_views(80, seed=1)  # unseen images
    dets = toy_model.detect(images, min_score=0.01)
    assert average_precision(dets, boxes, labels, cls=0) > 0.8
    assert average_precision(dets, boxes, labels, cls=1) > 0.8


def test_detect_api_shapes_and_determinism(toy_model):
    images = toy_views(5, seed=2)[0]
    a, b = toy_model.detect(images), toy_model.detect(images)
    assert len(a) == 5
    for da, db in zip(a, b):
        assert da.boxes.dtype == np.float32 and da.boxes.shape == (len(da), 4)
        assert da.scores.dtype == np.float32 and da.labels.dtype == np.int64
        assert np.all(da.scores >= 0.3) and np.all(np.diff(da.scores) <= 0)
        assert set(da.labels.tolist()) <= {0, 1}
        assert np.all(da.boxes[:, 2] >= da.boxes[:, 0]) and np.all(da.boxes[:, 2:] <= 64)
        np.testing.assert_array_equal(da.boxes, db.boxes)
        np.testing.assert_array_equal(da.scores, db.scores)
    # batching does not change a result
    single = toy_model.detect(images[3:4])[0]
    np.testing.assert_allclose(single.boxes, a[3].boxes, atol=1e-4)


def test_detect_rejects_bad_images(toy_model):
    with pytest.raises(TypeError, match="uint8"):
        toy_model.detect(np.zeros((2, 64, 64, 3), np.float32))
    with pytest.raises(ValueError, match="shape"):
        toy_model.detect(np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="multiple of 16"):
        toy_model.detect(np.zeros((1, 60, 64, 3), np.uint8))


def _saved(tmp_path, det):
    path = tmp_path / "w" / "door_detector.pt"
    detector.save(det.model, det.cfg, det.image_hw, path, accept_score=0.3)
    detector.write_manifest(path, {"metrics": {}})
    return path


def test_save_load_round_trip(tmp_path, toy_model):
    path = _saved(tmp_path, toy_model)
    loaded = detector.load(path)
    assert loaded.accept_score == pytest.approx(0.3)
    images = toy_views(4, seed=3)[0]
    for a, b in zip(loaded.detect(images), toy_model.detect(images)):
        np.testing.assert_array_equal(a.boxes, b.boxes)
        np.testing.assert_array_equal(a.labels, b.labels)


def test_weights_errors(tmp_path, toy_model):
    with pytest.raises(detector.WeightsError, match="not found"):
        detector.load(tmp_path / "missing.pt")
    path = _saved(tmp_path, toy_model)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF                      # one flipped byte
    path.write_bytes(bytes(data))
    with pytest.raises(detector.WeightsError, match="sha256"):
        detector.load(path)
    path.write_bytes(b"not a torch file")             # garbage, even with a matching manifest
    detector.write_manifest(path, {})
    with pytest.raises(detector.WeightsError, match="corrupt"):
        detector.load(path)
    (path.parent / "manifest.json").unlink()
    with pytest.raises(detector.WeightsError, match="manifest"):
        detector.load(path)


def test_committed_weights_verify_and_run():
    manifest = json.loads((detector.WEIGHTS_DIR / "manifest.json").read_text())
    assert detector.DEFAULT_WEIGHTS.stat().st_size <= 20 * 2**20
    assert detector.sha256_file(detector.DEFAULT_WEIGHTS) == manifest["sha256"]
    det = detector.load()
    out = detector.detect(np.zeros((2, 128, 128, 3), np.uint8))
    assert len(out) == 2 and det.cfg.kind == manifest["config"]["kind"]
    assert set(manifest["data_seeds"]) >= {"train", "val", "test"}
    assert not set(manifest["data_seeds"]["train"]) & set(manifest["data_seeds"]["test"])


def test_nms_skips_a_suppressed_box_and_goes_on():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 10, 10], [20, 20, 30, 30], [0, 0, 9, 10]], np.float32)
    scores = np.array([0.9, 0.8, 0.7, 0.6], np.float32)
    assert nms(boxes, scores, 0.5).tolist() == [0, 2]


def test_average_precision_known_values():
    gt = [np.array([[0, 0, 10, 20]], np.float32), np.array([[5, 5, 15, 25]], np.float32)]
    gl = [np.array([0]), np.array([0])]
    perfect = [Detections(g.copy(), np.array([0.9], np.float32), np.array([0])) for g in gt]
    assert average_precision(perfect, gt, gl) == pytest.approx(1.0)
    # a false positive ranked between the two true ones: P = 1, 1/2, 2/3 at R = .5, .5, 1
    fp = Detections(np.array([[0, 0, 10, 20], [50, 50, 60, 60]], np.float32),
                    np.array([0.9, 0.8], np.float32), np.array([0, 0]))
    mixed = [fp, Detections(gt[1].copy(), np.array([0.7], np.float32), np.array([0]))]
    assert average_precision(mixed, gt, gl) == pytest.approx(0.5 * 1.0 + 0.5 * 2 / 3)
    # a closed-door detection does not count for the open class
    wrong_class = [Detections(g.copy(), np.array([0.9], np.float32), np.array([1])) for g in gt]
    assert average_precision(wrong_class, gt, gl) == 0.0
    assert np.isnan(average_precision(perfect, gt, [np.array([1]), np.array([1])]))


def test_size_head_trains_and_decodes():
    cfg = ModelConfig(width=16, box_head="size")
    model = fit(*toy_views(48, seed=4), cfg, epochs=1, seed=0, batch=16, log=lambda *_: None)
    out = detector.DoorDetector(model, cfg, (64, 64)).detect(np.zeros((2, 64, 64, 3), np.uint8), 0.0)
    assert len(out) == 2 and all(np.isfinite(d.boxes).all() for d in out)


def test_detr_head_builds_and_decodes():
    cfg = ModelConfig(kind="detr", width=16)
    model = build_model(cfg, (64, 64)).eval()
    det = detector.DoorDetector(model, cfg, (64, 64))
    out = det.detect(np.zeros((2, 64, 64, 3), np.uint8), min_score=0.0)
    assert len(out) == 2 and all(len(d) <= cfg.num_queries for d in out)


def test_ignored_boxes_are_neither_peaks_nor_background():
    """An ignored box (too small to judge) gets no heat peak and no negative loss on its cells."""
    from detector.losses import focal_loss, ignore_mask, ltrb_targets, split_ignored
    boxes = [np.array([[8, 8, 40, 60], [80, 16, 96, 48]], np.float32)]
    labels, ignore = [np.array([0, 0])], [np.array([False, True])]
    kept_b, kept_l, ign_b = split_ignored(boxes, labels, ignore)
    np.testing.assert_array_equal(kept_b[0], boxes[0][:1])
    np.testing.assert_array_equal(ign_b[0], boxes[0][1:])
    tgt = ltrb_targets(kept_b, kept_l, (128, 128))
    care = ignore_mask(ign_b, (128, 128))
    assert care.shape == (1, 1, 16, 16)
    assert care[0, 0, 2:6, 10:12].eq(0).all() and care[0, 0, 8:, :].eq(1).all()
    assert tgt["heat"][0, 0, 2:6, 10:12].max() < 0.05      # no peak on the ignored box
    # confident "door" logits on the ignored cells cost nothing once they are masked
    logits = torch.full((1, 2, 16, 16), -6.0)
    logits[0, 0, 2:6, 10:12] = 6.0
    assert focal_loss(logits, tgt["heat"], care) < focal_loss(logits, tgt["heat"]) - 1.0


def test_mirror_test_inference_is_mirror_symmetric(toy_model):
    """With ``flip_test`` a mirrored image gives exactly the mirrored boxes (same scores)."""
    images = toy_views(6, seed=5)[0]
    toy_model.flip_test = True
    try:
        a = toy_model.detect(images, min_score=0.05)
        b = toy_model.detect(np.ascontiguousarray(images[:, :, ::-1]), min_score=0.05)
    finally:
        toy_model.flip_test = False
    assert sum(len(d) for d in a) > 0
    for da, db in zip(a, b):
        mirrored = np.stack([64 - db.boxes[:, 2], db.boxes[:, 1], 64 - db.boxes[:, 0], db.boxes[:, 3]], 1)
        ka, kb = np.lexsort((da.boxes[:, 0], -da.scores)), np.lexsort((mirrored[:, 0], -db.scores))
        np.testing.assert_allclose(da.scores[ka], db.scores[kb], atol=1e-5)
        np.testing.assert_allclose(da.boxes[ka], mirrored[kb], atol=1e-3)


def test_two_level_targets_assign_boxes_by_scale():
    """levels=2: a small door and the large door around it (a door seen through a door) get their
    heat peaks on different levels, so one cell never has to hold both."""
    from detector.losses import pyramid_targets
    from detector.model import SCALE_SPLIT_PX
    small = np.array([56, 40, 72, 88], np.float32)    # sqrt(16 x 48) = 27.7 px  -> stride 8
    large = np.array([40, 8, 88, 120], np.float32)    # sqrt(48 x 112) = 73.3 px -> stride 16
    assert np.sqrt(16 * 48) < SCALE_SPLIT_PX <= np.sqrt(48 * 112)
    t8, t16 = pyramid_targets([np.stack([small, large])], [np.array([0, 0])], [np.zeros((0, 4), np.float32)],
                              (128, 128))
    assert t8["heat"].shape == (1, 2, 16, 16) and t16["heat"].shape == (1, 2, 8, 8)
    assert t8["heat"][0, 0, 8, 8] == 1.0 and t16["heat"][0, 0, 4, 4] == 1.0
    assert t8["heat"].eq(1.0).sum() == 1 and t16["heat"].eq(1.0).sum() == 1
    np.testing.assert_allclose(t8["box"][0, :, 8, 8].numpy(), small / 8)
    np.testing.assert_allclose(t16["box"][0, :, 4, 4].numpy(), large / 16)
    assert t8["care"].shape == (1, 1, 16, 16) and t16["care"].eq(1).all()


def test_two_level_decoding_keeps_a_nested_pair():
    """A peak on each level at the same image centre decodes to two boxes, each at its own stride."""
    from detector.boxes import decode_centernet
    out = {"heat": torch.full((1, 2, 16, 16), -8.0), "ltrb": torch.zeros((1, 4, 16, 16)),
           "heat16": torch.full((1, 2, 8, 8), -8.0), "ltrb16": torch.zeros((1, 4, 8, 8))}
    out["heat"][0, 0, 7, 7] = 4.0       # cell centre (60, 60) px
    out["ltrb"][0, :, 7, 7] = torch.log(torch.tensor([1.0, 3.0, 1.0, 3.0]))   # 16 x 48 px box
    out["heat16"][0, 0, 3, 3] = 3.0     # cell centre (56, 56) px
    out["ltrb16"][0, :, 3, 3] = torch.log(torch.tensor([1.5, 3.0, 1.5, 3.0]))  # 48 x 96 px box
    d = decode_centernet(out, max_dets=16, min_score=0.3, image_hw=(128, 128))[0]
    assert len(d) == 2 and d.labels.tolist() == [0, 0]
    np.testing.assert_allclose(d.boxes[0], [52, 36, 68, 84], atol=1e-4)
    np.testing.assert_allclose(d.boxes[1], [32, 8, 80, 104], atol=1e-4)


def test_two_level_head_trains_decodes_and_mirrors():
    cfg = ModelConfig(width=16, box_head="ltrb", levels=2)
    model = fit(*toy_views(48, seed=6), cfg, epochs=1, seed=0, batch=16, log=lambda *_: None)
    det = detector.DoorDetector(model, cfg, (64, 64), flip_test=True)
    images = toy_views(4, seed=7)[0]
    a = det.detect(images, min_score=0.0)
    b = det.detect(np.ascontiguousarray(images[:, :, ::-1]), min_score=0.0)
    assert len(a) == 4 and all(np.isfinite(d.boxes).all() and len(d) <= det.max_dets for d in a)
    for da, db in zip(a, b):  # the mirror test stays exactly mirror-symmetric with two levels
        np.testing.assert_allclose(np.sort(da.scores), np.sort(db.scores), atol=1e-5)
    with pytest.raises(ValueError, match="ltrb"):
        build_model(ModelConfig(box_head="size", levels=2))


def test_scan_evidence_takes_boxes_from_the_door_score():
    """Door evidence counts boxes from the detector's ``door_score`` (chosen on validation scans),
    falling back to its ``accept_score``; an explicit ``accept_score`` wins."""
    from roomseg_jax.explore.doors.evidence import scan_evidence

    class Probe:
        def __init__(self, door_score):
            self.door_score, self.seen = door_score, []

        def detect(self, images, min_score=None):
            self.seen.append(min_score)
            return [Detections(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64))
                    for _ in images]

    args = (np.zeros((1, 2, 32, 32, 3), np.uint8), np.ones((1, 2, 32, 32), np.float32),
            np.zeros((1, 2, 3), np.float32), np.ones((1, 40, 40), bool), np.full((1, 2), 20.0, np.float32))
    for door_score, explicit, expected in ((0.85, None, 0.85), (None, None, None), (0.85, 0.4, 0.4)):
        probe = Probe(door_score)
        scan_evidence(probe, *args, CameraIntrinsics(width=32, height=32), 3.0, accept_score=explicit)
        assert probe.seen == [expected]


def test_folded_batchnorm_is_the_same_network():
    """detect runs the net with each BatchNorm folded into its convolution: no BatchNorm left, the
    same outputs up to float rounding on random weights and statistics, the saved model untouched."""
    from detector.model import fold_batchnorm
    torch.manual_seed(int(np.random.default_rng().integers(1 << 30)))
    model = build_model(ModelConfig(width=16, box_head="ltrb", levels=2))
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):   # statistics far from the identity
            m.running_mean.uniform_(-2, 2), m.running_var.uniform_(0.2, 3), m.weight.data.uniform_(0.5, 2)
    model.eval()
    folded = fold_batchnorm(model)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules()) > 5
    x = torch.rand(3, 3, 64, 64) * 255
    with torch.inference_mode():
        a, b = model(x), folded(x)
    for k in a:
        torch.testing.assert_close(b[k], a[k], rtol=1e-4, atol=1e-4)
