"""Non-Darcy (Forchheimer) flow from the flow levels of a multi-rate hold.

    dp/L = mu v / k + beta rho v^2      <=>      y = (dp/L) / (mu v) = 1/k + beta x,   x = rho v / mu

with the superficial velocity v = Q / A (A = pack width x flow width).  A least-squares line
through one point per flow level (the level means, :func:`labkit.reduction.levels.line_fit`)
gives 1/k (intercept) and beta (slope, 1/m) with their standard errors; the Darcy permeability
k = 1/intercept has u(k) = u(intercept) / intercept^2.

The sensors' systematic errors move every level alike, so the regression's scatter does not see
them: :func:`sensor_budget` perturbs each input (flow gain and offset, dp gain and zero offset,
pack width, port spacing, flow width, the viscosity method, the temperature through mu and rho) by
its standard uncertainty, refits, and combines the central-difference terms in quadrature with
the regression standard error (nu = n_levels - 2), GUM 5.1.2 and G.4.

The Forchheimer number Fo = k beta rho v / mu is the ratio of the inertial to the
viscous pressure drop; the non-Darcy share of the pressure drop is Fo / (1 + Fo).
Zeng & Grigg (2006) put the onset of significant non-Darcy flow at a 10 % share,
Fo = 0.11.

References
----------
* Forchheimer, P. (1901) Wasserbewegung durch Boden. Z. Ver. Deutsch. Ing. 45, 1782-1788.
* Zeng, Z. & Grigg, R. (2006) A criterion for non-Darcy flow in porous media.
  Transport in Porous Media 63, 57-69.

Units: SI throughout (m^3/s, Pa, Pa s, kg/m^3, m, m^2).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.constants import DARCY
from labkit.errors import FluidRangeError
from labkit.fluids import viscosity_kernel
from labkit.fluids.density import density_kernel
from labkit.reduction.levels import flow_level_labels, line_fit
from labkit.uncertainty.propagation import Term, combine, coverage_factor

__all__ = ["ForchheimerFit", "forchheimer_fit", "forchheimer_number", "FO_CRITICAL", "stage_forchheimer", "offset_free_regression_u",
           "MIN_RATES", "SAME_RATE_PERCENT", "sensor_budget", "LevelMeans", "beta_is_distinguishable"]

#: Zeng & Grigg (2006): the non-Darcy pressure drop is 10 % of the total at Fo = 0.11 (0.1 / 0.9).
FO_CRITICAL = 0.11
#: distinct flow levels needed for the two-parameter fit with a residual (n - 2 >= 1).
MIN_RATES = 3
#: level means closer than this [% of their median] are one rate in :func:`forchheimer_fit`.
SAME_RATE_PERCENT = 0.1


def forchheimer_number(k, beta, rho, v, mu):
    r"""The Forchheimer number, the ratio of the inertial to the viscous pressure gradient.

    .. math:: \mathrm{Fo} = \frac{k \beta \rho v}{\mu}

    Parameters
    ----------
    k : float or array_like
        Darcy permeability [m^2].
    beta : float or array_like
        Forchheimer (inertial) coefficient [1/m].
    rho : float or array_like
        Fluid density [kg/m^3].
    v : float or array_like
        Superficial velocity Q / A [m/s].
    mu : float or array_like
        Dynamic viscosity [Pa s].

    Returns
    -------
    float or numpy.ndarray
        Fo [1]; the non-Darcy share of the pressure drop is Fo / (1 + Fo).

    Notes
    -----
    Valid for steady single-phase flow through a rigid pack; Fo > 0.11 (10 % of the pressure
    drop inertial) marks significant non-Darcy flow (Zeng & Grigg 2006).

    References
    ----------
    Zeng, Z. & Grigg, R. (2006) A criterion for non-Darcy flow in porous media. Transport in
    Porous Media 63, 57-69.

    >>> round(forchheimer_number(5e-10, 2e5, 1000.0, 0.01, 1e-3), 6)
    1.0
    """
    return k * beta * rho * v / mu


def beta_is_distinguishable(beta, regression_u, n_levels) -> bool:
    """Whether a fitted beta differs from zero: |beta| >= t_0.975(n_levels - 2) u_regression.

    The t test of beta = 0 against the scatter of the level means about the line, with the
    regression's n_levels - 2 degrees of freedom (:func:`labkit.uncertainty.propagation.coverage_factor`).
    The sensor terms stay out: a gain scales beta and cannot make a zero beta non-zero.

    Parameters
    ----------
    beta : float
        The fitted slope [1/m].
    regression_u : float
        Its regression standard error [1/m].
    n_levels : int
        The flow levels fitted.

    Returns
    -------
    bool
        True where |beta| >= t u; with an exact line (u = 0) any non-zero beta.
    """
    return bool(abs(beta) >= coverage_factor(n_levels - 2) * regression_u)


@dataclass
class ForchheimerFit:
    """Result of :func:`forchheimer_fit` (SI units; NaN where not computed).

    ``*_u`` is the regression's standard error from :func:`forchheimer_fit` and the combined
    standard uncertainty once :func:`sensor_budget` has added the sensor terms; ``*_regression_u``
    is always the regression's alone, ``*_dof`` and ``*_U95`` follow ``*_u``.
    """

    n_rates: int
    darcy_permeability: float = np.nan  # m^2, 1 / intercept
    darcy_permeability_u: float = np.nan
    beta: float = np.nan  # 1/m
    beta_u: float = np.nan
    fo_base: float = np.nan  # at the lowest rate
    fo_max: float = np.nan  # at the highest rate
    beta_distinguishable: bool | None = None  # |beta| >= t(n - 2) u_regression(beta)
    status: str = "skipped"  # "pass" | "fail" | "skipped"
    reason: str = ""
    regression_dof: int = 0  # n_levels - 2
    darcy_permeability_regression_u: float = np.nan
    beta_regression_u: float = np.nan
    darcy_permeability_dof: float = np.nan
    darcy_permeability_U95: float = np.nan
    beta_dof: float = np.nan
    beta_U95: float = np.nan
    budget: dict | None = None  # quantity -> the combined Result's qc.json entry (sensor_budget)

    def to_dict(self) -> dict:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}  # flat: no deep copy (asdict)


def _line(q, dp, mu, rho, length, area):
    """The Forchheimer line of level means: ``(a, b, u(a), u(b), n - 2)`` of y = a + b x (SI)."""
    v = q / area
    fit = line_fit(rho * v / mu, (dp / length) / (mu * v))
    return fit.intercept, fit.slope, fit.intercept_u, fit.slope_u, fit.dof


def forchheimer_fit(q, dp, mu, rho, *, length, area, fo_limit=FO_CRITICAL, same_rate_percent=SAME_RATE_PERCENT):
    r"""Fit the Forchheimer equation to the mean state of each flow level.

    .. math::

        \frac{\Delta p}{L} = \frac{\mu v}{k} + \beta \rho v^2
        \quad\Longleftrightarrow\quad
        \underbrace{\frac{\Delta p}{L \mu v}}_{y} = \frac{1}{k} + \beta\,\underbrace{\frac{\rho v}{\mu}}_{x},
        \qquad v = Q / A

    A least-squares line y = a + b x (:func:`labkit.reduction.levels.line_fit`) gives
    k = 1/a with u(k) = u(a) / a^2 and beta = b with u(beta) = u(b) (k = 1); Fo
    (:func:`forchheimer_number`) is evaluated at the lowest and the highest velocity.

    Parameters
    ----------
    q : array_like
        Mean flow rate of each level [m^3/s].
    dp : array_like
        Mean differential pressure of each level [Pa].
    mu : array_like
        Mean viscosity of each level [Pa s].
    rho : array_like
        Fluid density of each level [kg/m^3].
    length : float
        Port spacing L [m].
    area : float
        Flow area A = pack width x flow width [m^2].
    fo_limit : float
        Fo above which the check fails [1] (Zeng & Grigg 2006: 0.11).
    same_rate_percent : float
        Rates closer than this [% of their median] count as one level (the flow-level rule of
        :func:`labkit.reduction.levels.flow_level_labels` with one record a level).

    Returns
    -------
    ForchheimerFit
        With fewer than :data:`MIN_RATES` distinct rates nothing is fitted (status "skipped" with
        the reason); ``status`` is "fail" where Fo at the highest rate exceeds ``fo_limit``, else
        "pass". A non-positive intercept gives beta but no k.

    Notes
    -----
    Valid for steady single-phase flow through a pack that does not change between the levels
    (a multi-rate sequence within one hold, API RP 19D / ISO 13503-5); points with a
    non-finite value or a non-positive rate or dp are left out. beta is distinguishable from zero
    where |beta| >= t_0.975(n - 2) u(beta) (:func:`beta_is_distinguishable`). The standard errors
    are the regression's alone; :func:`sensor_budget` adds the sensors'.

    References
    ----------
    * Forchheimer, P. (1901) Wasserbewegung durch Boden. Z. Ver. Deutsch. Ing. 45, 1782-1788.
    * Zeng, Z. & Grigg, R. (2006) A criterion for non-Darcy flow in porous media. Transport in
      Porous Media 63, 57-69.
    """
    q, dp, mu, rho = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (q, dp, mu, rho))
    ok = np.isfinite(q) & np.isfinite(dp) & np.isfinite(mu) & np.isfinite(rho) & (q > 0) & (dp > 0)
    q, dp, mu, rho = q[ok], dp[ok], mu[ok], rho[ok]
    distinct = flow_level_labels(q, gap_percent=same_rate_percent, min_records=1)[1]
    if distinct < MIN_RATES:
        return ForchheimerFit(n_rates=distinct, reason=f"distinct flow rates: {distinct}; the Forchheimer fit "
                                                         f"needs at least {MIN_RATES}")
    if not (length > 0 and area > 0):
        return ForchheimerFit(n_rates=distinct, reason="no positive port spacing and flow area")
    v = q / area
    a, b, ua, ub, dof = _line(q, dp, mu, rho, length, area)
    regression = dict(regression_dof=dof, beta_regression_u=ub, beta_dof=float(dof))
    if not a > 0:
        return ForchheimerFit(n_rates=distinct, beta=b, beta_u=ub, **regression,
                              beta_distinguishable=beta_is_distinguishable(b, ub, q.size),
                              reason=f"intercept 1/k = {a:.4g} 1/m^2 is not positive: no Darcy permeability")
    return _with_darcy_permeability(a, b, ua, ub, dof, v, mu, rho, distinct, fo_limit)


def _with_darcy_permeability(a, b, ua, ub, dof, v, mu, rho, distinct, fo_limit) -> ForchheimerFit:
    """The fit of :func:`forchheimer_fit` with a positive intercept ``a``: k = 1/a, and Fo at the lowest and
    the highest velocity ``v`` judged against ``fo_limit``."""
    regression = dict(regression_dof=dof, beta_regression_u=ub, beta_dof=float(dof))
    k = 1.0 / a
    order = np.argsort(v)
    lo, hi = order[0], order[-1]
    fo_base = forchheimer_number(k, b, rho[lo], v[lo], mu[lo])
    fo_max = forchheimer_number(k, b, rho[hi], v[hi], mu[hi])
    fail = fo_max > fo_limit
    share = fo_max / (1 + fo_max)
    return ForchheimerFit(
        n_rates=distinct, darcy_permeability=k, darcy_permeability_u=ua / a**2, beta=b, beta_u=ub,
        fo_base=fo_base, fo_max=fo_max, beta_distinguishable=beta_is_distinguishable(b, ub, v.size),
        status="fail" if fail else "pass", **regression, darcy_permeability_regression_u=ua / a**2,
        darcy_permeability_dof=float(dof),
        reason=(f"Fo = {fo_max:.3g} at the highest rate {'>' if fail else '<='} {fo_limit:g} "
                f"(non-Darcy share of dp {100 * share:.1f} %)"),
    )


@dataclass(frozen=True)
class LevelMeans:
    """The mean state of each flow level of a hold and the cell geometry: what the fit sees (SI).

    ``q`` [m^3/s], ``dp`` [Pa], ``mu`` [Pa s], ``rho`` [kg/m^3], ``t`` [K] and ``p`` [Pa] one value
    a level; ``width`` the window's mean pack width [m]; ``length`` the port spacing and
    ``flow_width`` the cell's flow width [m]; the brine's ``salinity`` [wt %] and the
    ``viscosity_method`` the reduction used (to re-evaluate mu and rho at another temperature).
    """

    q: np.ndarray
    dp: np.ndarray
    mu: np.ndarray
    rho: np.ndarray
    t: np.ndarray
    p: np.ndarray
    width: float
    length: float
    flow_width: float
    salinity: float = 2.0
    viscosity_method: str = "reference-grid"


def offset_free_regression_u(lv: LevelMeans):
    r"""The regression standard errors of the Forchheimer line with the dp zero offset fitted out.

    A zero offset c common to every level adds c / (L mu v) to y = dp / (L mu v) of the line
    y = a + b x (:func:`forchheimer_fit`): a curvature the line cannot follow, which the
    residuals of the line take up.  Where the offset is a budget term of its own
    (:func:`sensor_budget`) the residuals of the line would count it a second time, so the
    scatter comes from the line with the offset as a third parameter,

    .. math::

        y_i = a + b x_i + c z_i, \qquad z_i = \frac{1}{L \mu_i v_i}, \qquad
        s_3^2 = \frac{\sum r_i^2}{n - 3},

    and the line's standard errors are s_3 sqrt(diag((X'X)^-1)) with X = [1, x] (unweighted, as
    the line is fitted): the line's own standard errors scaled by s_3 / s_2.

    Parameters
    ----------
    lv : LevelMeans
        The level means and geometry of the fit.

    Returns
    -------
    tuple of float
        ``(u(1/k) [1/m^2], u(beta) [1/m], nu)`` with nu = n - 3; None with fewer than four levels
        (no residual degree of freedom once the offset is fitted) or a singular design.

    Notes
    -----
    Valid where the level means scatter independently about the Forchheimer law plus a common
    offset (Gauss-Markov); the offset itself is not taken from this fit (the sensor term carries
    it), only the scatter.

    References
    ----------
    * JCGM 100:2008 (GUM), 3.4.2 and F.2.4.5 (a systematic effect is counted once).
    """
    area = lv.width * lv.flow_width
    v = lv.q / area
    x = lv.rho * v / lv.mu
    n = x.size
    if n < 4:
        return None
    line = line_fit(x, (lv.dp / lv.length) / (lv.mu * v))
    # Frisch-Waugh: the three-parameter residuals are the line's less their projection on z's
    # residuals about the line in x
    z_about_line = line_fit(x, 1.0 / (lv.length * lv.mu * v)).residuals
    zz = float(z_about_line @ z_about_line)
    if not zz > 0:
        return None
    resid = line.residuals - (float(line.residuals @ z_about_line) / zz) * z_about_line
    s2_line = float(line.residuals @ line.residuals) / (n - 2)
    if not s2_line > 0:
        return 0.0, 0.0, n - 3
    scale = np.sqrt(float(resid @ resid) / (n - 3) / s2_line)
    return float(line.intercept_u * scale), float(line.slope_u * scale), n - 3


def _k_beta(q, dp, mu, rho, length, area):
    a, b, *_ = _line(q, dp, mu, rho, length, area)
    return (1.0 / a if a > 0 else np.nan), b


def _temperature_state(lv: LevelMeans, dt):
    """mu and rho of every level at its temperature + ``dt`` [K] (mu scaled by the method's ratio)."""
    t = lv.t + dt
    ratio = viscosity_kernel(t, lv.p, lv.salinity, lv.viscosity_method)[0] / \
        viscosity_kernel(lv.t, lv.p, lv.salinity, lv.viscosity_method)[0]
    return lv.mu * ratio, density_kernel(t, lv.p, lv.salinity)


def _perturbed(lv: LevelMeans, name, step):
    """(k, beta) refitted with input ``name`` moved by ``step`` (its unit, SI)."""
    q, dp, mu, rho, w, length, flow_width = lv.q, lv.dp, lv.mu, lv.rho, lv.width, lv.length, lv.flow_width
    if name == "flow_rate":
        q = q * (1.0 + step / float(np.mean(lv.q)))
    elif name == "flow_rate_offset":
        q = q + step
    elif name == "differential_pressure":
        dp = dp * (1.0 + step / float(np.mean(lv.dp)))
    elif name == "differential_pressure_offset":
        dp = dp + step
    elif name == "pack_width":
        w = w + step
    elif name == "port_spacing":
        length = length + step
    elif name == "flow_width":
        flow_width = flow_width + step
    elif name == "viscosity_method":
        mu = mu * (1.0 + step / float(np.mean(lv.mu)))
    elif name == "temperature":
        mu, rho = _temperature_state(lv, step)
    return _k_beta(q, dp, mu, rho, length, w * flow_width)


def _central_difference(lv: LevelMeans, name, h):
    """d(k, beta)/d(input) by a central difference over +-h, one-sided where the fluid property
    range ends (a :class:`labkit.errors.FluidRangeError` on one side); NaN where neither side works."""
    sides = {}
    for sign in (1.0, -1.0):
        try:
            sides[sign] = _perturbed(lv, name, sign * h)
        except FluidRangeError:
            sides[sign] = None
    if sides[1.0] is not None and sides[-1.0] is not None:
        (kp, bp), (km, bm) = sides[1.0], sides[-1.0]
        return (kp - km) / (2 * h), (bp - bm) / (2 * h)
    k0, b0 = _k_beta(lv.q, lv.dp, lv.mu, lv.rho, lv.length, lv.width * lv.flow_width)
    if sides[1.0] is not None:
        (kp, bp), (km, bm), span = sides[1.0], (k0, b0), h
    elif sides[-1.0] is not None:
        (kp, bp), (km, bm), span = (k0, b0), sides[-1.0], h
    else:
        return np.nan, np.nan
    return (kp - km) / span, (bp - bm) / span


def _sensor_terms(lv: LevelMeans, specs, viscosity_rel):
    """The sensors' terms of :func:`sensor_budget`: ``(terms of k, terms of beta, inputs without a
    sensitivity)``, each sensitivity a central difference over +-u (a step of 1e-4 of the estimate,
    0.01 K for the temperature, where u = 0)."""
    q_bar, dp_bar, mu_bar = float(np.mean(lv.q)), float(np.mean(lv.dp)), float(np.mean(lv.mu))
    t_bar = float(np.mean(lv.t))
    inputs = (  # name, estimate, u, unit
        ("flow_rate", q_bar, specs.flow_rate_rel * q_bar, "m3/s"),
        ("flow_rate_offset", 0.0, specs.flow_rate_abs, "m3/s"),
        ("differential_pressure", dp_bar, specs.dp_rel * dp_bar, "Pa"),
        ("differential_pressure_offset", 0.0, specs.dp_abs, "Pa"),
        ("pack_width", lv.width, specs.width_abs, "m"),
        ("port_spacing", lv.length, specs.port_spacing_abs, "m"),
        ("flow_width", lv.flow_width, specs.flow_width_abs, "m"),
        ("viscosity_method", mu_bar, viscosity_rel * mu_bar, "Pa s"),
        ("temperature", t_bar, specs.temperature_abs, "K"),
    )
    scale_of = {"flow_rate_offset": q_bar, "differential_pressure_offset": dp_bar}
    k_terms, b_terms, missing = [], [], []
    for name, x, u, unit in inputs:
        h = u if u > 0 else (0.01 if name == "temperature" else 1e-4 * (scale_of.get(name) or x))
        ck, cb = _central_difference(lv, name, h)
        if not (np.isfinite(ck) or np.isfinite(cb)):
            missing.append(name)
        k_terms.append(Term(name, x, u, 0.0 if not np.isfinite(ck) else ck, unit))
        b_terms.append(Term(name, x, u, 0.0 if not np.isfinite(cb) else cb, unit))
    return k_terms, b_terms, missing


def sensor_budget(fit: ForchheimerFit, lv: LevelMeans, specs, viscosity_rel) -> ForchheimerFit:
    r"""``fit`` with the sensors' terms combined with its regression standard errors.

    Each input x_i is moved by +-u(x_i) and the line refitted (a central difference):

    .. math::

        c_i = \frac{f(x_i + u_i) - f(x_i - u_i)}{2 u_i}, \qquad
        u_c^2(f) = \sum_i (c_i u_i)^2 + u_\mathrm{reg}^2(f), \qquad f \in \{k, \beta\}

    The inputs (names as in the stage budget, :func:`labkit.uncertainty.stage.stage_terms`): the
    flow-rate gain (``flow_rate``, u = p Q-bar) and zero offset, the dp gain and zero offset, the
    pack width zeroing (the flow area), the port spacing, the flow width, the viscosity method
    (a gain on mu) and the temperature offset (mu and rho re-evaluated at T + dT). The regression
    term is the scatter with the dp zero offset fitted out (:func:`offset_free_regression_u`,
    nu = n_levels - 3), so that the offset, a term of its own, is not counted again through the
    curvature it gives the line; with three levels, or no dp offset term, it is the line's
    (nu = n_levels - 2); U95 and nu_eff follow Welch-Satterthwaite
    (:func:`labkit.uncertainty.propagation.combine`). A term with u = 0 keeps its sensitivity
    (a step of 1e-4 of the estimate, 0.01 K for the temperature) and contributes nothing; a
    term whose perturbed states lie outside the fluid property range on both sides is left out
    (sensitivity 0) with a note in the budget.

    Parameters
    ----------
    fit : ForchheimerFit
        The fit of ``lv`` (:func:`forchheimer_fit`).
    lv : LevelMeans
        The level means and geometry the fit used.
    specs : labkit.uncertainty.specs.Specs
        The sensor standard uncertainties (SI, k = 1).
    viscosity_rel : float
        Relative standard uncertainty of the viscosity method [1].

    Returns
    -------
    ForchheimerFit
        ``beta_u`` and ``darcy_permeability_u`` combined, with ``*_dof``, ``*_U95`` and
        ``budget`` (the qc.json entries of beta and the Darcy k); ``fit`` unchanged where nothing
        was fitted.

    Notes
    -----
    Valid where f is close to linear within +-u of each input (the relative uncertainties are
    below a few percent); the inputs are taken as uncorrelated (GUM 5.1.2). A gain that is the
    same at every level scales the line: k ~ Q L / (dp mu W w) and beta ~ dp W^2 w^2 / (L Q^2 rho)
    move together with the stage k; the zero offsets and the temperature act level by level.

    References
    ----------
    * JCGM 100:2008 (GUM), 5.1.3 (sensitivity coefficients by finite differences), 5.1.2, G.4.
    """
    if not np.isfinite(fit.beta):
        return fit
    from dataclasses import replace

    k_terms, b_terms, missing = _sensor_terms(lv, specs, viscosity_rel)
    nu, ua, ub = float(fit.regression_dof), None, fit.beta_regression_u
    offset_free = offset_free_regression_u(lv) if specs.dp_abs > 0 else None
    if offset_free is not None:
        ua, ub, nu = offset_free
    b_terms.append(Term("regression_standard_error", fit.beta, ub, 1.0, "1/m", float(nu)))
    beta = combine("beta", fit.beta, 1.0, "1/m", b_terms)
    out = dict(beta_u=beta.u, beta_dof=beta.dof, beta_U95=beta.U95, budget={"beta": beta.to_dict()})
    if np.isfinite(fit.darcy_permeability):
        uk = fit.darcy_permeability_regression_u if ua is None else ua * fit.darcy_permeability**2
        k_terms.append(Term("regression_standard_error", fit.darcy_permeability, uk, 1.0, "m2", float(nu)))
        k = combine("darcy_permeability", fit.darcy_permeability, DARCY, "D", k_terms)
        out.update(darcy_permeability_u=k.u * DARCY, darcy_permeability_dof=k.dof,
                   darcy_permeability_U95=k.U95 * DARCY)
        out["budget"]["darcy_permeability"] = k.to_dict()
    _note_budget(out["budget"], offset_free, nu, missing)
    return replace(fit, **out)


def _note_budget(budget, offset_free, nu, missing):
    """The notes of :func:`sensor_budget`'s entries: how the regression term was taken, and the
    inputs left out for want of a sensitivity."""
    if offset_free is not None:
        for entry in budget.values():
            entry["note"] = ("regression_standard_error: the scatter about the line with the dp zero offset "
                             f"fitted out (nu = {nu}), the offset being its own term")
    if missing:  # outside the fluid property range on both sides: the term is left out, and said so
        for entry in budget.values():
            entry["note"] = "; ".join(filter(None, [entry.get("note"), f"no sensitivity to {', '.join(missing)} "
                                                    "(the fluid properties are not defined at the perturbed "
                                                    "states): left out"]))


def stage_forchheimer(q, dp, t_k, p_pa, mu, width, *, flow_width, length, salinity=2.0, gap_percent=5.0,
                      min_records=5, fo_limit=FO_CRITICAL, window=None, specs=None, viscosity_method="reference-grid",
                      viscosity_rel=None):
    """:func:`forchheimer_fit` on the flow levels of one hold's window records.

    Parameters
    ----------
    q, dp, t_k, p_pa, mu, width : array_like, one value per window record
        Flow rate [m^3/s], differential pressure [Pa], temperature [K], absolute pore pressure
        [Pa], viscosity [Pa s] and pack width [m].
    flow_width : float
        Flow width of the cell [m]; the flow area is the window's mean pack width x ``flow_width``.
    length : float
        Port spacing [m].
    salinity : float
        KCl mass fraction [wt %] of the brine (:func:`labkit.fluids.density.density_kernel`).
    gap_percent, min_records
        The flow-level rule (:func:`labkit.reduction.levels.flow_level_labels`); a level keeps
        its records with every value finite and dp > 0, and needs ``min_records`` of them.
    fo_limit : float
        See :func:`forchheimer_fit`.
    window : labkit.reduction.summary.HoldWindow, optional
        The hold whose window records the arrays are: its flow levels
        (:meth:`~labkit.reduction.summary.HoldWindow.flow_levels`, found once a hold) are used.
    specs : labkit.uncertainty.specs.Specs, optional
        The sensor standard uncertainties: with them the fit's uncertainties are combined with the
        sensor terms (:func:`sensor_budget`); None: the regression's standard errors alone.
    viscosity_method : str
        The viscosity method the reduction used (mu re-evaluated at a perturbed temperature).
    viscosity_rel : float, optional
        Relative standard uncertainty of the viscosity method [1] (default: the method's own,
        :func:`labkit.uncertainty.specs.viscosity_standard_uncertainty`).

    Returns
    -------
    ForchheimerFit
        Of the level means of Q, dp and mu, with rho at the mean T and p of each level.
    """
    arrays = [np.asarray(a, dtype=float) for a in (q, dp, t_k, p_pa, mu)]
    ok = arrays[1] > 0
    for a in arrays:
        ok &= np.isfinite(a)
    known = window.flow_levels(gap_percent, min_records) if window is not None else None
    labels, n_levels = known if known is not None else flow_level_labels(arrays[0], gap_percent=gap_percent,
                                                                          min_records=min_records)
    labels = np.where(ok, labels, -1)
    keep = np.bincount(labels[labels >= 0], minlength=n_levels) >= min_records
    n_kept = int(keep.sum())
    if n_kept < MIN_RATES:
        return ForchheimerFit(n_rates=n_kept, reason=f"flow levels in the window: {n_kept}; the "
                                                     f"Forchheimer fit needs at least {MIN_RATES}")
    # one label per record, the records of no kept level in the last bin (dropped): their NaNs touch
    # no level's sum; label -1 picks that last bin
    label = np.append(np.where(keep, np.cumsum(keep) - 1, n_kept), n_kept)[labels]
    count = np.bincount(label, minlength=n_kept + 1)[:-1]
    qm, dpm, tm, pm, mum = (np.bincount(label, weights=a, minlength=n_kept + 1)[:-1] / count for a in arrays)
    try:
        rho = density_kernel(np.array(tm), np.array(pm), salinity)
    except FluidRangeError as exc:  # outside the density grid: no beta, the run goes on
        return ForchheimerFit(n_rates=n_kept, reason=f"no brine density: {exc}")
    w = np.asarray(width, dtype=float)
    w = w[np.isfinite(w)]
    if w.size == 0:
        return ForchheimerFit(n_rates=n_kept, reason="no pack width in the window")
    area = float(w.mean()) * flow_width
    fit = forchheimer_fit(qm, dpm, mum, rho, length=length, area=area, fo_limit=fo_limit)
    if specs is None:
        return fit
    if viscosity_rel is None:
        from labkit.uncertainty.specs import viscosity_standard_uncertainty

        viscosity_rel = viscosity_standard_uncertainty(viscosity_method)
    ok_level = (qm > 0) & (dpm > 0)  # the points forchheimer_fit keeps (the means are finite)
    lv = LevelMeans(qm[ok_level], dpm[ok_level], mum[ok_level], np.asarray(rho, dtype=float)[ok_level],
                    tm[ok_level], pm[ok_level], float(w.mean()), length, flow_width, salinity, viscosity_method)
    return sensor_budget(fit, lv, specs, viscosity_rel)
