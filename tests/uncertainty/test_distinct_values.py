"""distinct_values and record_selector: what numpy.unique and fancy indexing give, found more cheaply."""
import numpy as np
import pytest

from labkit.uncertainty.stage import distinct_values, record_selector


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


@pytest.mark.parametrize("records, expected", [
    (np.array([3, 4, 5, 6]), slice(3, 7)),  # one run of consecutive records: a slice
    (np.array([7]), slice(7, 8)),
    (np.array([0, 1, 3, 4]), None),  # a gap: the indices themselves
    (np.array([2, 4, 3, 5]), None),  # the span of a run but not in order
    (np.array([], dtype=np.intp), None),
])
def test_record_selector_picks_the_same_records(records, expected):
    x = np.arange(10.0) * 1.5
    sel = record_selector(records)
    if expected is None:
        assert sel is records
    else:
        assert sel == expected
        assert np.shares_memory(x[sel], x)  # a view, not a copy
    np.testing.assert_array_equal(x[sel], x[records])
    assert record_selector(None) is None
