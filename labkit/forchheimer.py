"""Non-Darcy (Forchheimer) flow from the flow levels of a multi-rate hold.

    dp/L = mu v / k + beta rho v^2      <=>      y = (dp/L) / (mu v) = 1/k + beta x,   x = rho v / mu

with the superficial velocity v = Q / A (A = pack width x flow width).  An
ordinary least-squares line through one point per flow level (the level means)
gives 1/k (intercept) and beta (slope, 1/m) with their standard errors
(s^2 (X'X)^-1, s^2 the residual variance with n - 2 degrees of freedom); the
Darcy permeability k = 1/intercept has u(k) = u(intercept) / intercept^2.

The Forchheimer number Fo = k beta rho v / mu is the ratio of the inertial to the
viscous pressure drop; the non-Darcy share of the pressure drop is Fo / (1 + Fo).
Zeng & Grigg (2006) put the onset of significant non-Darcy flow at a 10 % share,
Fo = 0.11.

References
----------
* Forchheimer, P. (1901) Wasserbewegung durch Boden. Z. Ver. Deutsch. Ing. 45, 1782-1788.
* Zeng, Z. & Grigg, R. (2006) A criterion for non-Darcy flow in porous media.
  Transport in Porous Media 63, 57-69.
* CARBO Ceramics data sheets give beta in atm s^2/g; 1 atm s^2 / g = 101325 Pa s^2 / 1e-3 kg
  = 1.01325e8 1/m (Pa s^2 / kg = 1/m).

Units: SI throughout (m^3/s, Pa, Pa s, kg/m^3, m, m^2).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ForchheimerFit", "forchheimer_fit", "forchheimer_number", "FO_CRITICAL", "ATM_S2_PER_G", "flow_levels",
           "stage_forchheimer", "carboeconoprop_beta", "add_beta_comparison",
           "beta_from_atm_s2_per_g", "MIN_RATES"]

#: Zeng & Grigg (2006): the non-Darcy pressure drop is 10 % of the total at Fo = 0.11 (0.1 / 0.9).
FO_CRITICAL = 0.11
#: 1 atm s^2 / g in 1/m (CARBO's unit of beta).
ATM_S2_PER_G = 101325.0 / 1e-3
#: distinct flow levels needed for the two-parameter fit with a residual (n - 2 >= 1).
MIN_RATES = 3


def beta_from_atm_s2_per_g(beta):
    """beta [1/m] from CARBO's atm s^2 / g (the thesis transcribes the unit as "dm3 sec-1 g-1").

    >>> beta_from_atm_s2_per_g(0.00024)
    24318.0
    """
    return np.asarray(beta, dtype=float) * ATM_S2_PER_G if np.ndim(beta) else float(beta) * ATM_S2_PER_G


def forchheimer_number(k, beta, rho, v, mu):
    """Fo = k beta rho v / mu (dimensionless): inertial / viscous pressure drop."""
    return k * beta * rho * v / mu


@dataclass
class ForchheimerFit:
    """Result of :func:`forchheimer_fit` (SI units; NaN where not computed)."""

    n_rates: int
    darcy_permeability: float = np.nan  # m^2, 1 / intercept
    darcy_permeability_u: float = np.nan
    beta: float = np.nan  # 1/m
    beta_u: float = np.nan
    fo_base: float = np.nan  # at the lowest rate
    fo_max: float = np.nan  # at the highest rate
    beta_distinguishable: bool | None = None  # |beta| >= 2 u(beta)
    status: str = "skipped"  # "pass" | "fail" | "skipped"
    reason: str = ""

    def to_dict(self) -> dict:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}  # flat: no deep copy (asdict)


def _ols(x, y):
    """Intercept a, slope b and their standard errors for y = a + b x (n >= 3)."""
    n = x.size
    xm = x.mean()
    sxx = np.sum((x - xm) ** 2)
    b = np.sum((x - xm) * (y - y.mean())) / sxx
    a = y.mean() - b * xm
    s2 = np.sum((y - a - b * x) ** 2) / (n - 2)
    return a, b, np.sqrt(s2 * (1.0 / n + xm**2 / sxx)), np.sqrt(s2 / sxx)


def forchheimer_fit(q, dp, mu, rho, *, length, area, fo_limit=FO_CRITICAL, rel_tol=1e-3):
    """Fit dp/L = mu v / k + beta rho v^2 to flow levels.

    Parameters
    ----------
    q, dp, mu, rho : arrays, one value per flow level (mean flow rate [m^3/s],
        differential pressure [Pa], viscosity [Pa s], density [kg/m^3]).
    length : port spacing L [m];  area : flow area A [m^2] (pack width x flow width).
    fo_limit : the Forchheimer number above which the check fails (Zeng & Grigg 2006: 0.11).
    rel_tol : rates closer than this (relative) count as one level.

    Returns a :class:`ForchheimerFit`.  With fewer than :data:`MIN_RATES` distinct
    rates nothing is fitted (status "skipped" with the reason).  ``status`` is
    "fail" where Fo at the highest rate exceeds ``fo_limit``, else "pass".
    """
    q, dp, mu, rho = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (q, dp, mu, rho))
    ok = np.isfinite(q) & np.isfinite(dp) & np.isfinite(mu) & np.isfinite(rho) & (q > 0) & (dp > 0)
    q, dp, mu, rho = q[ok], dp[ok], mu[ok], rho[ok]
    distinct = 0 if q.size == 0 else 1 + int(np.count_nonzero(np.diff(np.sort(q)) > rel_tol * q.max()))
    if distinct < MIN_RATES:
        return ForchheimerFit(n_rates=distinct, reason=f"{distinct} distinct flow rate(s); the Forchheimer fit "
                                                         f"needs at least {MIN_RATES}")
    if not (length > 0 and area > 0):
        return ForchheimerFit(n_rates=distinct, reason="no positive port spacing and flow area")
    v = q / area
    x = rho * v / mu
    y = (dp / length) / (mu * v)
    a, b, ua, ub = _ols(x, y)
    if not a > 0:
        return ForchheimerFit(n_rates=distinct, beta=b, beta_u=ub,
                              reason=f"intercept 1/k = {a:.4g} 1/m^2 is not positive: no Darcy permeability")
    k = 1.0 / a
    order = np.argsort(v)
    lo, hi = order[0], order[-1]
    fo_base = forchheimer_number(k, b, rho[lo], v[lo], mu[lo])
    fo_max = forchheimer_number(k, b, rho[hi], v[hi], mu[hi])
    fail = fo_max > fo_limit
    share = fo_max / (1 + fo_max)
    return ForchheimerFit(
        n_rates=distinct, darcy_permeability=k, darcy_permeability_u=ua / a**2, beta=b, beta_u=ub,
        fo_base=fo_base, fo_max=fo_max, beta_distinguishable=bool(abs(b) >= 2 * ub),
        status="fail" if fail else "pass",
        reason=(f"Fo = {fo_max:.3g} at the highest rate {'>' if fail else '<='} {fo_limit:g} "
                f"(non-Darcy share of dp {100 * share:.1f} %)"),
    )


def flow_levels(q, *, gap_percent=5.0, min_records=5, rates_sorted=None):
    """Record-index groups (ascending indices) at distinct flow levels: the sorted rates split where
    consecutive ones differ by more than ``gap_percent`` of the median rate (the rule of the
    reduction's multi-rate fit, ``[multirate]`` settings); groups with fewer than ``min_records``
    are dropped. One sort (none when ``rates_sorted``, :func:`labkit.reduction.multirate.sorted_rates`
    of ``q``, is given); each record is labelled by the mid-gap thresholds."""
    q = np.asarray(q, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(q) & (q > 0)
    qv = q[ok]
    qs = np.sort(qv) if rates_sorted is None else rates_sorted
    n = qs.size
    if n == 0:
        return []
    median = qs[n // 2] if n % 2 else 0.5 * (qs[n // 2 - 1] + qs[n // 2])
    gaps = np.flatnonzero(np.diff(qs) > gap_percent / 100.0 * median)
    edges = 0.5 * (qs[gaps] + qs[gaps + 1])
    label = np.full(q.shape, -1, dtype=np.intp)
    label[ok] = np.searchsorted(edges, qv)
    counts = np.bincount(label[ok], minlength=edges.size + 1)
    return [np.flatnonzero(label == k) for k in np.flatnonzero(counts >= min_records)]


def stage_forchheimer(q, dp, t_k, p_pa, mu, width, *, flow_width, length, salinity=2.0, gap_percent=5.0,
                      min_records=5, fo_limit=FO_CRITICAL, groups=None):
    """:func:`forchheimer_fit` on the flow levels of one hold's window records (SI arrays).

    Per level the means of Q, dp, mu, T and p; rho from :func:`labkit.density.density_kernel`;
    the flow area is the window's mean pack width x ``flow_width``. ``groups``: the flow levels
    (:func:`flow_levels` of ``q``) when the caller has them already.
    """
    from .density import density_kernel
    from .errors import FluidRangeError

    arrays = [np.asarray(a, dtype=float) for a in (q, dp, t_k, p_pa, mu)]
    ok = np.all([np.isfinite(a) for a in arrays], axis=0) & (arrays[1] > 0)
    if groups is None:
        groups = flow_levels(arrays[0], gap_percent=gap_percent, min_records=min_records)
    groups = [g[ok[g]] for g in groups]
    groups = [g for g in groups if g.size >= min_records]
    if len(groups) < MIN_RATES:
        return ForchheimerFit(n_rates=len(groups), reason=f"{len(groups)} flow level(s) in the window; the "
                                                          f"Forchheimer fit needs at least {MIN_RATES}")
    label = np.full(arrays[0].shape, len(groups), dtype=np.intp)  # one label per record, then bincount means
    for k, g in enumerate(groups):
        label[g] = k
    count = np.bincount(label, minlength=len(groups) + 1)[:-1]
    # the records of no level share the last bin (dropped): their NaNs touch no level's sum
    qm, dpm, tm, pm, mum = (np.bincount(label, weights=a, minlength=len(groups) + 1)[:-1] / count for a in arrays)
    try:
        rho = density_kernel(np.array(tm), np.array(pm), salinity)
    except FluidRangeError as exc:  # outside the density grid: no beta, the run goes on
        return ForchheimerFit(n_rates=len(groups), reason=f"no brine density: {exc}")
    w = np.asarray(width, dtype=float)
    w = w[np.isfinite(w)]
    if w.size == 0:
        return ForchheimerFit(n_rates=len(groups), reason="no pack width in the window")
    area = float(w.mean()) * flow_width
    return forchheimer_fit(qm, dpm, mum, rho, length=length, area=area, fo_limit=fo_limit)


def carboeconoprop_beta(mesh="20/40"):
    """CARBOECONOPROP data-sheet beta for one mesh: ``(closure_stress_psi, beta_per_m)`` arrays.

    The bundled sheet (labkit/data/tds_carboeconoprop.csv, thesis appendix 10.3) gives the
    column ``beta_factor_dm3_per_s_g``: the thesis' transcription of the unit as
    "dm3 sec-1 g-1" is a garbled atm s^2/g, the unit of CARBO's beta (a pressure gradient
    over rho v^2 needs Pa s^2/kg = 1/m; dm3/(s g) has the wrong dimension).  Read as
    atm s^2/g the values (2.4e-4 to 1.5e-3) give 2.4e4-1.5e5 1/m, the size expected for
    20/40-40/70 ceramic packs; converted with :data:`ATM_S2_PER_G`.
    """
    import csv
    import io
    from importlib import resources

    text = (resources.files("labkit") / "data" / "tds_carboeconoprop.csv").read_text(encoding="utf-8")
    rows = [r for r in csv.DictReader(io.StringIO(text)) if r["mesh"] == mesh]
    if not rows:
        from .errors import ModelDataError

        raise ModelDataError(f"CARBOECONOPROP: no mesh {mesh!r} in the data sheet (20/40, 30/50, 40/70)")
    stress = np.array([float(r["closure_stress_psi"]) for r in rows])
    return stress, beta_from_atm_s2_per_g(np.array([float(r["beta_factor_dm3_per_s_g"]) for r in rows]))


def add_beta_comparison(comparison, stages, model_name=None):
    """Append the stages' beta to a ``tds:carboeconoprop-*`` comparison (validation.csv rows, quantity "beta").

    The data-sheet beta (:func:`carboeconoprop_beta`) is interpolated log-linearly in stress inside its
    range (never extrapolated); stages whose beta is missing or not distinguishable from zero
    (|beta| < 2 u) are listed in ``excluded``. The rows carry the V&V 20 columns with u_measured =
    ``beta_per_m_u`` and u_model = 0; beta stays out of the pass/fail summary (a note says so):
    data-sheet and lab beta commonly differ by a factor of two, beyond any fixed tolerance.
    """
    import pandas as pd

    name = model_name or comparison.model_name
    mesh = name.rsplit("-", 1)[-1]
    mesh = f"{mesh[:2]}/{mesh[2:]}" if len(mesh) == 4 and mesh.isdigit() else mesh
    if "beta_per_m" not in stages.columns:
        return comparison
    sheet_s, sheet_b = carboeconoprop_beta(mesh)
    rows, k = [], comparison.coverage
    for _, st in stages.iterrows():
        s, b, u = float(st["closure_stress_psi"]), float(st["beta_per_m"]), float(st.get("beta_per_m_u", np.nan))
        reason = None
        if not np.isfinite(b):
            reason = "no beta (fewer than 3 flow rates)"
        elif np.isfinite(u) and abs(b) < 2 * u:
            reason = "beta not distinguishable from zero (|beta| < 2 u)"
        elif s < sheet_s.min() or s > sheet_s.max():
            reason = f"outside the data sheet's {sheet_s.min():.0f}-{sheet_s.max():.0f} psi (not extrapolated)"
        if reason:
            comparison.excluded.append({"closure_stress_psi": s, "quantity": "beta", "reason": reason})
            continue
        model = float(np.exp(np.interp(s, sheet_s, np.log(sheet_b))))
        u_val = float(u) if np.isfinite(u) else 0.0
        rel = 100.0 * (b - model) / model
        rows.append({"closure_stress_psi": s, "quantity": "beta", "measured": b, "model": model, "abs_diff": b - model,
                     "rel_diff_percent": rel, "unit": "1/m", "stage": int(st["stage"]),
                     "interpolated": bool(not np.isclose(sheet_s, s, atol=25).any()),
                     "within_tolerance": bool(abs(rel) <= 100 * comparison.tolerance), "model_name": name,
                     "comparison_error": model - b, "u_measured": u_val, "u_model": 0.0, "u_val": u_val,
                     "normalised_error": (model - b) / u_val if u_val > 0 else np.nan,
                     "consistent": bool(abs(model - b) <= k * u_val)})
    if rows:
        extra = pd.DataFrame(rows, columns=comparison.table.columns)
        comparison.table = pd.concat([comparison.table, extra], ignore_index=True) if len(comparison.table) \
            else extra
    comparison.notes.append(f"beta compared with the {name} data sheet (atm s^2/g read as 1.01325e8 1/m) for "
                            f"information: {len(rows)} stage(s); not part of the pass/fail verdict")
    return comparison
