"""label_components: exact parity with scipy.ndimage.label (ids = 1 + min flat index), 4/8, vmap, compile once."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from roomseg_jax.kernels.labels import label_components, relabel_consecutive
from roomseg_jax.reference.labels import label_components as label_ref


@pytest.fixture(scope="module")
def label8():
    return jax.jit(lambda m: label_components(m, 8))


@pytest.fixture(scope="module")
def label4():
    return jax.jit(lambda m: label_components(m, 4))


@pytest.mark.parametrize("density", [0.3, 0.5, 0.6, 0.75])
def test_parity_with_scipy(label4, label8, rng, density):
    for _ in range(3):
        mask = rng.random((60, 90)) < density
        np.testing.assert_array_equal(np.asarray(label8(jnp.asarray(mask))), label_ref(mask, 8))
        np.testing.assert_array_equal(np.asarray(label4(jnp.asarray(mask))), label_ref(mask, 4))


def test_spiral_and_diagonal_contacts(label4, label8):
    mask = np.zeros((60, 90), bool)
    mask[5:55, 5] = mask[5, 5:85] = mask[5:55, 84] = mask[54, 10:85] = mask[10:54, 10] = True   # a long spiral-ish path
    for i in range(20):                         # a diagonal chain: one component 8-connected, 20 in 4
        mask[20 + i, 30 + i] = True
    got8, got4 = np.asarray(label8(jnp.asarray(mask))), np.asarray(label4(jnp.asarray(mask)))
    np.testing.assert_array_equal(got8, label_ref(mask, 8))
    np.testing.assert_array_equal(got4, label_ref(mask, 4))
    assert len(np.unique(got8)) - 1 == 2 and len(np.unique(got4)) - 1 == 21


def test_empty_and_full(label8):
    assert not np.asarray(label8(jnp.zeros((60, 90), bool))).any()
    full = np.asarray(label8(jnp.ones((60, 90), bool)))
    assert (full == 1).all()


def test_relabel_consecutive():
    lab = np.array([[0, 7, 7], [30, 0, 12]], np.int32)
    np.testing.assert_array_equal(relabel_consecutive(lab), [[0, 1, 1], [3, 0, 2]])
    np.testing.assert_array_equal(relabel_consecutive(np.array([[5, 5]])), [[1, 1]])


def test_vmap_equals_loop_and_compiles_once(rng):
    masks = rng.random((4, 60, 90)) < 0.55
    batched = jax.jit(jax.vmap(label_components))(jnp.asarray(masks))
    one = jax.jit(chex.assert_max_traces(lambda m: label_components(m), n=1))   # a fresh function: its own trace count
    for b in range(4):
        np.testing.assert_array_equal(np.asarray(one(jnp.asarray(masks[b]))), np.asarray(batched[b]))


def test_bad_input_raises_clear_errors():
    with pytest.raises(ValueError, match="connectivity must be 4 or 8"):
        label_components(jnp.zeros((4, 4), bool), 6)
    with pytest.raises(ValueError, match="one grid"):
        label_components(jnp.zeros((2, 4, 4), bool))
    with pytest.raises(TypeError, match="must be bool"):
        label_components(jnp.zeros((4, 4), jnp.int32))


@pytest.mark.data
def test_real_ground_truth_rooms_match_scipy(ipa_maps_dir):
    """Rooms of a real ground truth (8-connected components of pixels > 250) as scipy finds them."""
    import cv2
    gray = cv2.imread(str(ipa_maps_dir / "lab_ipa_gt_segmentation.png"), cv2.IMREAD_GRAYSCALE)
    mask = gray > 250
    got = np.asarray(jax.jit(label_components)(jnp.asarray(mask)))
    np.testing.assert_array_equal(got, label_ref(mask, 8))
    assert len(np.unique(got)) - 1 >= 10


def test_nested_vmap(rng):
    masks = rng.random((2, 2, 20, 30)) < 0.5
    out = jax.jit(jax.vmap(jax.vmap(lambda m: label_components(m, 4))))(jnp.asarray(masks))
    for i in range(2):
        for j in range(2):
            np.testing.assert_array_equal(np.asarray(out[i, j]), label_ref(masks[i, j], 4))
