"""distinct_values: the sorted distinct values and the inverse indices, as numpy.unique gives them."""
import numpy as np
import pytest

from labkit.uncertainty.stage import distinct_values


@pytest.mark.parametrize("x", [
    np.array([393.15, 394.25, 393.15, 392.05, 394.25]),  # a logged temperature: few distinct values
    np.random.default_rng(7).normal(394.0, 0.2, 1000),  # every value distinct
    np.round(np.random.default_rng(8).normal(394.0, 0.3, 5000), 1) + 273.15,
    np.array([1.0]),
    np.array([], dtype=float),
    np.array([3.0, np.nan, 1.0, np.nan]),  # NaN: numpy's own rule (one NaN, last)
    np.arange(12.0).reshape(3, 4)[::-1],  # not one-dimensional: the inverse has x's shape
])
def test_distinct_values_are_numpys(x):
    values, inverse = distinct_values(x)
    want_values, want_inverse = np.unique(x, return_inverse=True)
    np.testing.assert_array_equal(values, want_values)
    assert values.dtype == want_values.dtype
    np.testing.assert_array_equal(inverse, want_inverse.reshape(np.shape(x)))
    np.testing.assert_array_equal(values[inverse], x)  # rebuilds x
