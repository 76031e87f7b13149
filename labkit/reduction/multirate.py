"""The multi-rate Darcy fit: dp = a + b Q over the flow levels of one hold."""
from __future__ import annotations

import numpy as np

__all__ = ["multirate_fit", "flow_level_labels", "sorted_rates", "sorted_median"]


def sorted_rates(q):
    """The finite positive rates of ``q``, sorted: what the flow-level rules split (shared by the
    multi-rate fit and the Forchheimer levels of a hold, so the window's rates are sorted once)."""
    q = np.asarray(q, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.sort(q[np.isfinite(q) & (q > 0)])


def sorted_median(qs):
    """The median of an already sorted array (``np.median`` without its partition)."""
    n = qs.size
    return qs[n // 2] if n % 2 else 0.5 * (qs[n // 2 - 1] + qs[n // 2])


def flow_level_labels(q, *, gap_percent=5.0, min_records_per_rate=5, rates_sorted=None):
    """The flow level of every record: ``(labels, n_levels)``.

    The positive finite rates are sorted and split where consecutive ones differ by more than
    ``gap_percent`` of their median; levels with fewer than ``min_records_per_rate`` records are
    dropped. ``labels[i]`` is the level (0 = the lowest kept) of record i, or -1 (no finite
    positive rate, or a dropped level). One sort of the rates (no argsort), then O(n);
    ``rates_sorted`` (:func:`sorted_rates` of ``q``) saves the sort.
    """
    q = np.asarray(q, dtype=float)
    labels = np.full(q.size, -1, dtype=np.intp)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(q) & (q > 0)
    if not ok.any():
        return labels, 0
    qv = q[ok]
    qs = np.sort(qv) if rates_sorted is None else rates_sorted
    cuts = np.flatnonzero(np.diff(qs) > gap_percent / 100.0 * sorted_median(qs)) + 1
    # the levels are separated by gaps, so a rate's level is the number of level starts <= it
    level = np.searchsorted(qs[cuts], qv, side="right")
    counts = np.bincount(level, minlength=cuts.size + 1)
    keep = counts >= min_records_per_rate
    renumber = np.where(keep, np.cumsum(keep) - 1, -1)
    labels[ok] = renumber[level]
    return labels, int(keep.sum())


def multirate_fit(flow_rate, differential_pressure, *, gap_percent=5.0, min_records_per_rate=5, rates_sorted=None):
    """Least-squares dp = a + b Q over records at two or more distinct flow levels.

    Flow levels are found by sorting the rates and splitting where consecutive
    rates differ by more than ``gap_percent`` of the median rate; levels with
    fewer than ``min_records_per_rate`` records are left out (:func:`flow_level_labels`).
    Returns None with fewer than two levels, else a dict: slope [Pa/(m^3/s)], intercept [Pa],
    r2, n_rates, levels (mean rate of each level [m^3/s]), n.  ``rates_sorted``: :func:`sorted_rates`
    of ``flow_rate``, used where every such rate has a finite dp (the same records), else sorted here.
    """
    q = np.asarray(flow_rate, dtype=float)
    dp = np.asarray(differential_pressure, dtype=float)
    ok = np.isfinite(q) & np.isfinite(dp) & (q > 0)
    q, dp = q[ok], dp[ok]
    if q.size < 2 * min_records_per_rate:
        return None
    same = rates_sorted is not None and rates_sorted.size == q.size  # q[ok] holds exactly those rates
    labels, n_levels = flow_level_labels(q, gap_percent=gap_percent, min_records_per_rate=min_records_per_rate,
                                         rates_sorted=rates_sorted if same else None)
    if n_levels < 2:
        return None
    sel = labels >= 0
    x, y, lab = q[sel], dp[sel], labels[sel]
    xm, ym = x.mean(), y.mean()
    sxx = np.sum((x - xm) ** 2)
    slope = np.sum((x - xm) * (y - ym)) / sxx
    intercept = ym - slope * xm
    resid = y - (intercept + slope * x)
    sst = np.sum((y - ym) ** 2)
    r2 = 1.0 - np.sum(resid**2) / sst if sst > 0 else np.nan
    levels = np.bincount(lab, weights=x, minlength=n_levels) / np.bincount(lab, minlength=n_levels)
    return {"slope": float(slope), "intercept": float(intercept), "r2": float(r2), "n_rates": n_levels,
            "levels": [float(v) for v in levels], "n": int(x.size), "mean_dp": float(ym)}
