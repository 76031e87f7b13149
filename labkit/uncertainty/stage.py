"""Per-stage uncertainty of the mean permeability, width and conductivity (see :mod:`.propagation`).

The sensitivities are means of per-record derivatives over the averaging window (a systematic
error shifts every record); the Monte Carlo evaluates the model per record, the window's
records gathered into at most :data:`MC_GROUPS` groups of neighbouring dp (:func:`record_groups`).
"""
from __future__ import annotations

import numpy as np

from labkit.constants import HOUR, LAB_COLUMNS, VALIDATED_QUANTITIES
from labkit.errors import FluidRangeError
from labkit.uncertainty.propagation import Term, combine, draw_errors, monte_carlo_result, type_a
from labkit.uncertainty.specs import Specs, viscosity_shape, viscosity_standard_uncertainty

__all__ = ["window_slice", "record_selector", "viscosity_model", "effective_viscosity_method", "stage_terms", "stage_uncertainty", "record_groups",
           "MC_GROUPS", "MC_CHUNK"]

def window_slice(t, row) -> slice:
    """Record indices of a stage's averaging window.

    Parameters
    ----------
    t : numpy.ndarray [s]
        Record times, sorted.
    row : mapping
        A stages.csv row with ``window_start_h`` and ``window_end_h`` [h].

    Returns
    -------
    slice
        The records from ``window_start_h`` to ``window_end_h``, both inclusive (to 1e-6 s).
    """
    a = int(np.searchsorted(t, row["window_start_h"] * HOUR - 1e-6, side="left"))
    b = int(np.searchsorted(t, row["window_end_h"] * HOUR + 1e-6, side="right"))
    return slice(a, b)


def effective_viscosity_method(attrs) -> str:
    """The viscosity method whose values the records carry.

    Parameters
    ----------
    attrs : mapping
        The ``viscosity`` variable's attributes (``method``, and ``bias_corrected_against`` where
        ``[fluid] correct_viscosity_bias`` divided the values by 1 + the method's known bias).

    Returns
    -------
    str
        The reference the correction moved the values to, else the method that computed them
        (``reference-grid`` when the attributes name none).
    """
    return attrs.get("bias_corrected_against") or attrs.get("method", "reference-grid")


def distinct_values(x):
    """The distinct values of ``x`` in ascending order and, for each value of ``x``, the index of
    its own: what ``numpy.unique(x, return_inverse=True)`` returns, found by hashing
    (:func:`pandas.factorize`, linear in the size of ``x``) and sorting the distinct values only.

    Parameters
    ----------
    x : array_like of float

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The sorted distinct values, and the indices (the shape of ``x``) that rebuild ``x`` from them.
    """
    import pandas as pd

    x = np.asarray(x, dtype=float)
    codes, uniques = pd.factorize(x.ravel(), use_na_sentinel=True)
    if codes.size and codes.min() < 0:  # a NaN: numpy's rules for it
        return np.unique(x, return_inverse=True)
    uniques = np.asarray(uniques, dtype=float)
    order = np.argsort(uniques, kind="stable")
    rank = np.empty(order.size, dtype=np.intp)
    rank[order] = np.arange(order.size)
    return uniques[order], rank[codes].reshape(x.shape)


def viscosity_model(ds, p_pa):
    """The viscosity the reduction used, as functions of temperature at one pressure.

    A bias-corrected viscosity (``[fluid] correct_viscosity_bias``) is the reference's
    (:func:`effective_viscosity_method`): its kernel and uncertainty are used.

    ``mu_of_t(T)`` evaluates the kernel the reduction used; ``dmu_dt_at(T)`` is its central
    difference over +-0.05 K (one-sided at the edge of the method's range) at a temperature or,
    vectorised, at an array of them (each distinct temperature once).

    Parameters
    ----------
    ds : xarray.Dataset or mapping
        The records; ``viscosity.attrs`` name the method and salinity [wt %] the reduction used.
    p_pa : float [Pa]
        Absolute pore pressure.

    Returns
    -------
    tuple of callables
        ``(mu_of_t, dmu_dt_at)``: viscosity [Pa s] and dmu/dT [Pa s/K] of a temperature [K].
    """
    import warnings

    from labkit.fluids import FluidRangeWarning, viscosity_kernel

    attrs = ds["viscosity"].attrs if "viscosity" in ds else {}
    method = effective_viscosity_method(attrs)
    salinity = float(attrs.get("salinity_wt_percent", 2.0))

    def mu_of_t(t):
        t = np.asarray(t, dtype=float)
        with warnings.catch_warnings():  # the reduction's viscosity step reports the range (a QC note)
            warnings.simplefilter("ignore", FluidRangeWarning)
            return viscosity_kernel(t, np.full(t.shape, p_pa), salinity, method)[0]

    def dmu_dt_at(t0, h=0.05):
        if np.ndim(t0):
            values, inverse = distinct_values(t0)
            try:
                m = mu_of_t(np.concatenate([values - h, values + h]))
                return ((m[values.size:] - m[:values.size]) / (2 * h))[inverse]
            except FluidRangeError:  # a record at the edge of the range: one-sided, one at a time
                return np.array([dmu_dt_at(float(v), h) for v in values])[inverse]
        for lo, hi in ((t0 - h, t0 + h), (t0, t0 + h), (t0 - h, t0)):
            try:
                m = mu_of_t(np.array([lo, hi]))
            except FluidRangeError:
                continue
            return float((m[1] - m[0]) / (hi - lo))
        return 0.0

    return method, salinity, mu_of_t, dmu_dt_at


#: at most this many record groups carry the Monte Carlo's per-record model (:func:`record_groups`)
MC_GROUPS = 16
#: draws evaluated at a time (memory: MC_CHUNK x MC_GROUPS values per array)
MC_CHUNK = 8192


def _u_rel_abs(x, rel, ab):
    return float(np.hypot(rel * x, ab))


def stage_terms(m: dict, specs: Specs, mu_rel: float, mu_shape: tuple = ()) -> dict:
    """Input terms per quantity from the stage means ``m`` (SI).

    ``m`` holds the input means q, dp, w, L, W, T, mu; the output means k, w_out, kw with their
    Type A uncertainties ua_k, ua_w, ua_kw and degrees of freedom nu_k, nu_w, nu_kw; and for
    y = k and kw the means of the per-record derivatives (``m["d_k"]`` etc.: ``q`` = mean y_j/Q_j,
    ``dp`` = mean y_j/dp_j, ``w`` = mean y_j/w_j, ``T`` = mean y_j mu'(T_j)/mu_j).

    A gain on a reading (the ``*_percent`` part, the lengths, the viscosity method) has
    c x = e y for y ~ x^e; a zero offset (the ``*_absolute`` part, the width zeroing, the
    temperature) has c = mean_j dy_j/dx.

    Parameters
    ----------
    m : dict
        The stage means and per-record derivative means described above (SI).
    specs : Specs
        The sensor specifications (standard uncertainties, k = 1).
    mu_rel : float [1]
        Relative standard uncertainty of the viscosity method.
    mu_shape : tuple
        The stated distribution of the viscosity method's error
        (:func:`labkit.uncertainty.specs.viscosity_shape`; () a normal).

    Returns
    -------
    dict
        Quantity (``permeability``, ``width``, ``conductivity``) -> list of :class:`Term`.
    """
    sh = specs.shape

    def flow_terms(y, d, with_width):
        terms = [
            Term("flow_rate", m["q"], specs.flow_rate_rel * m["q"], y / m["q"], "m3/s", shape=sh("flow_rate_rel")),
            Term("flow_rate_offset", 0.0, specs.flow_rate_abs, d["q"], "m3/s", shape=sh("flow_rate_abs")),
            Term("differential_pressure", m["dp"], specs.dp_rel * m["dp"], -y / m["dp"], "Pa", shape=sh("dp_rel")),
            Term("differential_pressure_offset", 0.0, specs.dp_abs, -d["dp"], "Pa", shape=sh("dp_abs")),
            Term("port_spacing", m["L"], specs.port_spacing_abs, y / m["L"], "m", shape=sh("port_spacing_abs")),
            Term("flow_width", m["W"], specs.flow_width_abs, -y / m["W"], "m", shape=sh("flow_width_abs")),
            Term("viscosity_method", m["mu"], mu_rel * m["mu"], y / m["mu"], "Pa s", shape=mu_shape),
            Term("temperature", m["T"], specs.temperature_abs, d["T"], "K", shape=sh("temperature_abs")),
        ]
        if with_width:
            terms.insert(4, Term("pack_width", m["w"], specs.width_abs, -d["w"], "m", shape=sh("width_abs")))
        return terms

    return {
        "permeability": flow_terms(m["k"], m["d_k"], True) + [
            Term("scatter_type_a", m["k"], m["ua_k"], 1.0, "m2", m["nu_k"])],
        "width": [Term("pack_width", m["w"], specs.width_abs, 1.0, "m", shape=sh("width_abs")),
                  Term("scatter_type_a", m["w_out"], m["ua_w"], 1.0, "m", m["nu_w"])],
        "conductivity": flow_terms(m["kw"], m["d_kw"], False) + [
            Term("scatter_type_a", m["kw"], m["ua_kw"], 1.0, "m3", m["nu_kw"])],
    }


def _finite_mean(x):
    x = np.asarray(x, dtype=float)
    if x.size:
        with np.errstate(over="ignore", invalid="ignore"):
            m = float(x.mean())
        if np.isfinite(m):  # every value finite (a NaN or inf would not give a finite mean): no copy
            return m
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else np.nan


_INPUTS = (("q", "flow_rate"), ("dp", "differential_pressure"), ("w", "pack_width"), ("T", "temperature"),
           ("mu", "viscosity"), ("p", "pore_pressure_abs"))


def record_selector(records):
    """What picks the records ``records`` out of an array.

    Parameters
    ----------
    records : numpy.ndarray of int or None
        Ascending record indices; None for all records.

    Returns
    -------
    slice or numpy.ndarray or None
        A slice when the indices are one run of consecutive records (indexing with it gives a view,
        not a copy: the same values in the same order), else ``records`` itself.
    """
    if records is None or not isinstance(records, np.ndarray) or records.ndim != 1 or records.size == 0:
        return records
    first, last = int(records[0]), int(records[-1])
    if first < 0 or last - first != records.size - 1 or (records.size > 1 and not (np.diff(records) == 1).all()):
        return records
    return slice(first, last + 1)


class _Picked:
    """The window records of each variable (of ``records``, indices within the window; None: all),
    as float arrays, each taken once a stage: the stage means and the per-record sensitivities read
    the same records."""

    def __init__(self, ds, sl, records=None):
        self.ds, self.sl, self.records, self.cache = ds, sl, record_selector(records), {}

    def __call__(self, var):
        x = self.cache.get(var)
        if x is None:
            x = np.asarray(self.ds[var].values[self.sl], dtype=float)
            x = self.cache[var] = x if self.records is None else x[self.records]
        return x


def _means(ds, sl, config, records=None, pick=None):
    """Stage means and Type A statistics; the flow quantities (inputs, k, k w) over ``records``
    (indices within the window, None: all), the pack width over the whole window.  ``pick``: the
    :class:`_Picked` records of the stage (default: new ones)."""
    pick = pick or _Picked(ds, sl, records)
    m = {}
    for key, var in _INPUTS:
        m[key] = _finite_mean(pick(var)) if var in ds else np.nan
    if not np.isfinite(m["p"]):
        m["p"] = float(config.si("fluid", "atmospheric_pressure"))
    m["L"], m["W"] = config.si("cell", "port_spacing"), config.si("cell", "flow_width")
    stats = {}
    for key, var in (("k", "permeability"), ("w_out", "pack_width"), ("kw", "conductivity")):
        x = (ds[var].values[sl] if key == "w_out" else pick(var)) if var in ds else np.array([])
        mean, ua, n, n_eff, r1 = type_a(x)
        short = key.split("_")[0]
        m[key], m[f"ua_{short}"], m[f"nu_{short}"] = mean, ua, max(n_eff - 1.0, 0.0)
        stats[var] = {"n": n, "n_eff": n_eff, "lag1_autocorrelation": r1, "dof": max(n_eff - 1.0, 0.0)}
    return m, stats


def _records(ds, sl, y_var, records=None, pick=None):
    """The window records (of ``records``, indices within the window; None: all) with a finite
    output ``y_var`` and finite inputs: a dict of arrays (SI).  ``pick``: the :class:`_Picked`
    records of the stage (default: new ones); where every record counts, the arrays are its own."""
    pick = pick or _Picked(ds, sl, records)
    rec = {key: pick(var) for key, var in _INPUTS[:5]}
    rec["y"] = pick(y_var)
    inputs_ok = pick.cache.get("_inputs_ok")
    if inputs_ok is None:
        with np.errstate(invalid="ignore"):
            inputs_ok = (rec["q"] > 0) & (rec["dp"] > 0) & (rec["w"] > 0) & (rec["mu"] > 0) & np.isfinite(rec["T"])
        pick.cache["_inputs_ok"] = inputs_ok
    ok = np.isfinite(rec["y"]) & inputs_ok
    if ok.all():
        return rec
    return {k: v[ok] for k, v in rec.items()}


def _derivative_means(rec, dmu_dt_at, dmu_dt_mean):
    """Means over the records of y_j/Q_j, y_j/dp_j, y_j/w_j and y_j mu'(T_j)/mu_j (see :func:`stage_terms`).

    ``dmu_dt_at(T)``: dmu/dT [Pa s/K] at each record's temperature."""
    y = rec["y"]
    if not y.size:
        return {"q": np.nan, "dp": np.nan, "w": np.nan, "T": np.nan}
    dmu = dmu_dt_at(rec["T"]) if dmu_dt_mean != 0.0 else np.zeros(y.size)
    return {"q": float(np.mean(y / rec["q"])), "dp": float(np.mean(y / rec["dp"])),
            "w": float(np.mean(y / rec["w"])), "T": float(np.mean(y * dmu / rec["mu"]))}


def record_groups(rec, max_groups=MC_GROUPS):
    """The records gathered into at most ``max_groups`` groups of neighbouring dp, for the Monte Carlo.

    Each group b carries Y_b = sum_j y_j / n over its records and y-weighted harmonic means
    X_b = sum_j y_j / sum_j (y_j / x_j) of Q, dp and w, and the y-weighted mean temperature, so
    that sum_b Y_b / X_b = mean_j y_j / x_j: a zero offset moves the grouped mean as it moves the
    mean of the records (to first order exactly; the second-order remainder is set by the spread of
    1/x within a group).  With no more records than groups every record is its own group.

    Parameters
    ----------
    rec : dict of numpy.ndarray
        Per-record ``y`` (the output), ``q`` [m^3/s], ``dp`` [Pa], ``w`` [m] and ``T`` [K].
    max_groups : int
        Largest number of groups.

    Returns
    -------
    dict of numpy.ndarray
        The same keys, one value per group.
    """
    y = rec["y"]
    n = y.size
    order = np.argsort(rec["dp"], kind="stable")
    bounds = np.linspace(0, n, min(n, max_groups) + 1).astype(int)
    starts = bounds[:-1]

    def group_sum(v):
        return np.add.reduceat(v[order], starts)

    sy = group_sum(y)
    out = {"Y": sy / n}
    for key in ("q", "dp", "w"):
        out[key] = sy / group_sum(y / rec[key])
    out["T"] = group_sum(y * rec["T"]) / sy
    return out


def _per_record_draws(value, terms, m, groups, with_width, viscosity, draws, rng):
    """Monte Carlo draws of the mean of y over the records (SI): every drawn systematic error applied
    to every record group, the Type A error of the mean added from its t distribution.

    A gain that is the same for every record (port spacing, flow width, viscosity method) multiplies
    the mean; the flow-rate and dp gains and zero offsets, the width zeroing and the temperature
    offset act per group: the viscosity ratio mu(T_b + dT) / mu(T_b) is
    exp(tau_b ln(mu(T0 + dT) / mu(T0))) with tau_b = (dln mu/dT)(T_b) / (dln mu/dT)(T0), exact at the
    mean temperature T0 and to first order at every group's.
    """
    t = {term.name: term for term in terms}
    y_b, q_b, dp_b, w_b = groups["Y"], groups["q"], groups["dp"], groups["w"]
    out = np.empty(draws)
    for a in range(0, draws, MC_CHUNK):
        size = min(MC_CHUNK, draws - a)

        def e(name, size=size):
            term = t[name]
            return draw_errors(rng, term.u, term.dof, size, term.shape)

        common = (1.0 + e("port_spacing") / m["L"]) / (1.0 + e("flow_width") / m["W"]) \
            * (1.0 + e("viscosity_method") / m["mu"])
        num = (1.0 + e("flow_rate") / m["q"])[:, None]
        if t["flow_rate_offset"].u:
            num = num + e("flow_rate_offset")[:, None] / q_b
        den = (1.0 + e("differential_pressure") / m["dp"])[:, None]
        if t["differential_pressure_offset"].u:
            den = den + e("differential_pressure_offset")[:, None] / dp_b
        if with_width and t["pack_width"].u:
            den = den * (1.0 + e("pack_width")[:, None] / w_b)
        factor = num / den
        dt = e("temperature")
        if viscosity is not None and t["temperature"].u:
            mu_of_t, t0, tau_b = viscosity
            factor = factor * np.exp(np.log(mu_of_t(t0 + dt) / mu_of_t(np.array([t0])))[:, None] * tau_b)
        elif t["temperature"].u:  # outside the method's tabulated range: the linear temperature term
            common = common * (1.0 + dt * t["temperature"].c / value)
        out[a:a + size] = common * np.multiply(factor, y_b).sum(axis=1) + e("scatter_type_a")
    return out


def stage_uncertainty(ds, row, config, specs: Specs, rng=None, records=None) -> dict | None:
    """Uncertainty of one stage's mean permeability, width and conductivity.

    Parameters
    ----------
    ds : xarray.Dataset
        The per-record variables (SI).
    row : mapping
        The stage's stages.csv row (its averaging window).
    config : labkit.config.RunConfig
        The run configuration (port spacing, flow width, atmospheric pressure).
    specs : Specs
        The ``[uncertainty]`` section (standard uncertainties, method, draws, seed).
    rng : numpy.random.Generator, optional
        Monte Carlo random source (default: seeded with ``specs.seed``).
    records : numpy.ndarray of int, optional
        Indices within the window of the records the permeability and conductivity are averaged
        over (a multi-rate hold's base rate, :func:`labkit.reduction.levels.base_level_records`);
        None: every window record.  The Type A term is the scatter of these records about their
        mean, within one flow level.

    Returns
    -------
    dict or None
        ``permeability``, ``width``, ``conductivity`` (each a :class:`Result`),
        ``viscosity_method``, ``viscosity_u_percent``, ``dmu_dT_percent_per_K`` and the
        ``type_a`` statistics; None where the window has no finite positive means of
        Q, dp, w, mu, k and k w.

    Notes
    -----
    The models and their propagation are those of :mod:`labkit.uncertainty.propagation`
    (GUM linear, or JCGM 101 Monte Carlo with mu re-evaluated at the drawn temperature).
    """
    sl = window_slice(ds["time"].values, row)
    pick = _Picked(ds, sl, records)
    m, stats = _means(ds, sl, config, records, pick)
    if not all(np.isfinite(m[k]) and m[k] > 0 for k in ("q", "dp", "w", "mu", "k", "kw")):
        return None
    method, _sal, mu_of_t, dmu_dt_at = viscosity_model(ds, m["p"])
    mu_rel = specs.viscosity_rel if specs.viscosity_rel is not None else viscosity_standard_uncertainty(method)
    dmu_dt = dmu_dt_at(m["T"]) if np.isfinite(m["T"]) else 0.0
    recs, per_record = {}, []  # dmu/dT of the records' temperatures, once for each array of them

    def record_dmu_dt(t):
        for known, dmu in per_record:
            if known is t:
                return dmu
        per_record.append((t, dmu_dt_at(t)))
        return per_record[-1][1]

    for key, var in (("k", "permeability"), ("kw", "conductivity")):
        recs[key] = _records(ds, sl, var, records, pick)
        m[f"d_{key}"] = _derivative_means(recs[key], record_dmu_dt, dmu_dt)
    terms = stage_terms(m, specs, mu_rel, viscosity_shape(method, specs.viscosity_rel is not None))
    attrs = ds["viscosity"].attrs if "viscosity" in ds else {}
    out = {"viscosity_method": method, "viscosity_u_percent": 100 * mu_rel, "dmu_dT_percent_per_K":
           100 * dmu_dt / m["mu"], "type_a": stats}
    if attrs.get("bias_corrected_against"):
        out["viscosity_bias_corrected_from"] = attrs.get("method")
    mc = specs.method == "monte-carlo"
    for q in VALIDATED_QUANTITIES:
        scale, unit = LAB_COLUMNS[q].factor, LAB_COLUMNS[q].unit
        value = {"permeability": m["k"], "width": m["w_out"], "conductivity": m["kw"]}[q]
        res = combine(q, value, scale, unit, terms[q])
        if mc:
            rng = rng if rng is not None else np.random.default_rng(specs.seed)
            res = monte_carlo_result(res, _stage_draws(q, value, terms[q], m, recs, specs, mu_of_t, dmu_dt_at, rng) / scale)
        out[q] = res
    return out


def _stage_draws(q, value, terms, m, recs, specs, mu_of_t, dmu_dt_at, rng):
    """Monte Carlo draws of one quantity's stage mean (SI)."""
    if q == "width":  # w = mean w_j: the zeroing and the Type A error add
        return value + sum(draw_errors(rng, t.u, t.dof, specs.draws, t.shape) for t in terms)
    rec = recs["k" if q == "permeability" else "kw"]
    groups = record_groups(rec)
    viscosity = None
    t0 = float(np.sum(groups["Y"] * groups["T"]) / np.sum(groups["Y"]))
    mu_tab = _tabulated(mu_of_t, t0, specs.temperature_abs)
    if mu_tab is not None:
        s0 = dmu_dt_at(t0) / mu_tab(np.array([t0]))[0]
        s_b = dmu_dt_at(groups["T"]) / mu_of_t(groups["T"])
        viscosity = (mu_tab, t0, s_b / s0 if s0 != 0 else np.ones_like(s_b))
    return _per_record_draws(value, terms, m, groups, q == "permeability", viscosity, specs.draws, rng)


def _tabulated(mu_of_t, t0, u_t, n=49):
    """mu(T) tabulated over T0 +- 6 u(T) and interpolated (None outside the method's range)."""
    if not (np.isfinite(t0) and u_t > 0):
        return None
    grid = np.linspace(t0 - 6 * u_t, t0 + 6 * u_t, n)
    try:
        mu = mu_of_t(grid)
    except FluidRangeError:
        return None
    return lambda t: np.interp(t, grid, mu)
