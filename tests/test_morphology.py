"""Host morphology (roomseg_jax.morphology) against scipy.ndimage on fresh random maps."""

import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax import morphology as M


@pytest.mark.parametrize("radius", [0, 1, 2, 5])
def test_dilate_square_equals_scipy_iterated_3x3(radius):
    rng = np.random.default_rng()
    for shape, p in (((37, 53), 0.02), ((64, 41), 0.3), ((1, 9), 0.2)):
        mask = rng.random(shape) < p
        mask[0, 0] = mask[-1, -1] = True            # cells on the grid's edge
        want = ndimage.binary_dilation(mask, np.ones((3, 3), bool), iterations=radius) if radius else mask
        got = M.dilate_square(mask, radius)
        assert got.dtype == bool and got.shape == mask.shape
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_min_filter3_equals_scipy_with_inf_outside(dtype):
    rng = np.random.default_rng()
    v = rng.random((45, 67)).astype(dtype) * 100
    v[rng.random(v.shape) < 0.4] = np.inf
    v[0, :] = np.inf                                 # an all-inf edge row stays inf
    got = M.min_filter3(v)
    np.testing.assert_array_equal(got, ndimage.minimum_filter(v, size=3, mode="constant", cval=np.inf))
    assert got.dtype == dtype and not np.isnan(got).any()


def test_cells_equal_numpy_argwhere_on_fresh_random_masks():
    """Sparse, dense, empty and full masks, and windows cut out of a larger map (non-contiguous views,
    as the callers pass them): the same cells in the same row-major order, int64."""
    rng = np.random.default_rng()
    big = rng.random((90, 130)) < 0.1
    masks = [rng.random(shape) < p for shape, p in (((37, 53), 0.02), ((64, 41), 0.5), ((1, 9), 0.3), ((9, 1), 0.3))]
    masks += [np.zeros((5, 7), bool), np.ones((4, 6), bool), big[10:50, 33:101], big[::2, 5:]]
    for mask in masks:
        got = M.cells(mask)
        want = np.argwhere(mask)
        assert got.dtype == np.int64 and got.shape == want.shape
        np.testing.assert_array_equal(got, want)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="2-D"):
        M.dilate_square(np.zeros((2, 3, 4), bool), 1)
    with pytest.raises(ValueError, match="2-D"):
        M.cells(np.zeros((2, 3, 4), bool))
    with pytest.raises(ValueError, match="float32 / float64"):
        M.min_filter3(np.zeros((3, 3), np.int32))
