"""Measurement uncertainty, non-Darcy flow and hold stabilisation for every stage.

* :mod:`.specs`: the ``[uncertainty]`` configuration (standard uncertainties, k = 1).
* :mod:`.propagation`: GUM linear propagation (JCGM 100) and Monte Carlo (JCGM 101).
* :mod:`.stage`: the stage models k = Q mu L / (w W dp), w, k w = Q mu L / (W dp).
* :mod:`.trend`: the conductivity trend of a hold and the stabilisation check.
* :mod:`labkit.forchheimer`: beta and the Darcy permeability from the flow levels.

:func:`augment_stages` adds the contract columns to a stage table and returns the
qc.json additions (per-stage budgets) and the two checks ``non_darcy`` and
``hold_stabilisation`` (status pass/fail/skipped, the measured value next to the
criterion).
"""
from __future__ import annotations

import numpy as np

from ..constants import DARCY, HOUR
from .propagation import Result, combine, effective_sample_size, monte_carlo, type_a
from .specs import Specs, read_specs, viscosity_standard_uncertainty
from .stage import QUANTITIES, stage_uncertainty, window_slice
from .trend import conductivity_trend, stabilisation

__all__ = ["augment_stages", "stage_uncertainty", "read_specs", "Specs", "Result", "combine", "monte_carlo",
           "type_a", "effective_sample_size", "conductivity_trend", "stabilisation",
           "viscosity_standard_uncertainty", "UNCERTAINTY_COLUMNS", "METHODS", "thresholds", "stage_row",
           "summary_check", "non_darcy_check", "stabilisation_check", "base_rate_records", "stage_rng"]

METHODS = ("linear", "monte-carlo", "off")
#: the contract columns stages.csv gains
UNCERTAINTY_COLUMNS = (
    "permeability_D_u", "permeability_D_U95", "width_mm_u", "width_mm_U95", "conductivity_mDft_u",
    "conductivity_mDft_U95", "beta_per_m", "beta_per_m_u", "forchheimer_number", "forchheimer_number_base",
    "darcy_permeability_D", "darcy_permeability_D_u", "beta_distinguishable", "conductivity_trend_percent_per_h",
    "conductivity_trend_percent_per_h_u", "conductivity_trend_last_percent_per_h",
    "conductivity_trend_last_percent_per_h_u", "stabilisation_status",
)


def thresholds(config) -> dict:
    """The check thresholds: Fo limit, stabilisation limit [%/h] and window [h] (``[uncertainty]``)."""
    from ..errors import ConfigError
    from .specs import _quantity

    sec = config.data.get("uncertainty", {})
    out = {"fo_limit": float(sec.get("forchheimer_number_limit", 0.11)),
           "stabilisation_limit": float(sec.get("stabilisation_limit_percent_per_h", 0.5))}
    raw = sec.get("stabilisation_window", "10 h")
    out["stabilisation_window_h"] = _quantity("uncertainty.stabilisation_window", raw, "h", "s", "[time]") / HOUR
    if out["fo_limit"] <= 0 or out["stabilisation_limit"] <= 0:
        raise ConfigError("uncertainty: forchheimer_number_limit and stabilisation_limit_percent_per_h are > 0")
    return out


def _forchheimer_row(ds, sl, config, fo_limit, groups=None):
    from ..forchheimer import stage_forchheimer

    need = ("flow_rate", "differential_pressure", "temperature", "viscosity", "pack_width")
    if any(v not in ds for v in need):
        from ..forchheimer import ForchheimerFit

        return ForchheimerFit(n_rates=0, reason="no flow rate, dp, temperature, viscosity or width channel")
    p = ds["pore_pressure_abs"].values[sl] if "pore_pressure_abs" in ds else \
        np.full(sl.stop - sl.start, config.si("fluid", "atmospheric_pressure"))
    salinity = float(ds["viscosity"].attrs.get("salinity_wt_percent", config.get("fluid", "salinity_wt_percent")))
    return stage_forchheimer(
        ds["flow_rate"].values[sl], ds["differential_pressure"].values[sl], ds["temperature"].values[sl], p,
        ds["viscosity"].values[sl], ds["pack_width"].values[sl], flow_width=config.si("cell", "flow_width"),
        length=config.si("cell", "port_spacing"), salinity=salinity,
        gap_percent=config.get("multirate", "rate_gap_percent"),
        min_records=config.get("multirate", "min_records_per_rate"), fo_limit=fo_limit, groups=groups)


def _levels(ds, sl, config, rates_sorted=None):
    from ..forchheimer import flow_levels

    if "flow_rate" not in ds:
        return []
    return flow_levels(ds["flow_rate"].values[sl], gap_percent=config.get("multirate", "rate_gap_percent"),
                       min_records=config.get("multirate", "min_records_per_rate"), rates_sorted=rates_sorted)


def base_rate_records(ds, sl, config, groups=None):
    """Time and conductivity of the window records at the base flow rate (the level with the most
    records): rate steps of a multi-rate sequence would otherwise read as a trend under non-Darcy flow."""
    t, kw = ds["time"].values[sl], ds["conductivity"].values[sl]
    groups = _levels(ds, sl, config) if groups is None else groups
    if len(groups) < 2:
        return t, kw
    base = max(groups, key=len)  # ascending record indices
    return t[base], kw[base]


def stage_row(ds, row, config, specs, limits, rng=None, rates_sorted=None):
    """One stage: ``(columns, budget entry, Forchheimer dict, stabilisation dict)``; ``ds`` needs
    ``time`` and the per-record variables (``.values``, and ``.attrs`` of ``viscosity``).
    ``rates_sorted``: the window's finite positive flow rates sorted, when the caller has them."""
    t = ds["time"].values
    sl = window_slice(t, row)
    cols, entry = {c: np.nan for c in UNCERTAINTY_COLUMNS}, {"stage": int(row["stage"])}
    if specs.method != "off":
        unc = stage_uncertainty(ds, row, config, specs, rng)
        if unc is not None:
            for q, (col, _scale, _unit) in QUANTITIES.items():
                cols[f"{col}_u"], cols[f"{col}_U95"] = unc[q].u, unc[q].U95
                entry[q] = unc[q].to_dict()
            entry.update({k: unc[k] for k in ("viscosity_method", "viscosity_u_percent", "dmu_dT_percent_per_K",
                                              "type_a")})
    groups = _levels(ds, sl, config, rates_sorted)  # once per stage: for beta and for the base-rate trend
    fit = _forchheimer_row(ds, sl, config, limits["fo_limit"], groups)
    cols.update(beta_per_m=fit.beta, beta_per_m_u=fit.beta_u, forchheimer_number=fit.fo_max,
                forchheimer_number_base=fit.fo_base, darcy_permeability_D=fit.darcy_permeability / DARCY,
                darcy_permeability_D_u=fit.darcy_permeability_u / DARCY,
                beta_distinguishable=np.nan if fit.beta_distinguishable is None else fit.beta_distinguishable)
    fo = fit.to_dict()
    if fit.beta_distinguishable is False:
        fo["note"] = "beta is not distinguishable from zero (|beta| < 2 u): no measurable non-Darcy flow"
    if "conductivity" in ds:
        tw, kw = base_rate_records(ds, sl, config, groups)
        trend, u, _n = conductivity_trend(tw, kw)
        cols["conductivity_trend_percent_per_h"], cols["conductivity_trend_percent_per_h_u"] = trend, u
        stab = stabilisation(tw, kw, row["end_h"] * HOUR, limit=limits["stabilisation_limit"],
                             window_h=limits["stabilisation_window_h"], window_start_s=row["window_start_h"] * HOUR)
        if row.get("kind") != "test":
            stab = {**stab, "status": "skipped", "detail": "conditioning stage"}
        for col, key in (("conductivity_trend_last_percent_per_h", "trend_percent_per_h"),
                         ("conductivity_trend_last_percent_per_h_u", "u_percent_per_h")):
            cols[col] = np.nan if stab.get(key) is None else stab[key]
        cols["stabilisation_status"] = stab["status"]
    else:
        stab = {"status": "skipped", "detail": "no conductivity"}
    return cols, entry, {"stage": int(row["stage"]), **fo}, {"stage": int(row["stage"]), **stab}


def summary_check(name, per_stage, measured, limit_text):
    done = [s for s in per_stage if s["status"] in ("pass", "fail")]
    if not done:
        reasons = "; ".join(f"stage {s['stage']}: {s.get('reason') or s.get('detail')}" for s in per_stage)
        return {"check": name, "status": "skipped", "detail": reasons or "no stage"}
    worst = max(done, key=measured)
    status = "fail" if any(s["status"] == "fail" for s in done) else "pass"
    return {"check": name, "status": status,
            "detail": f"worst stage {worst['stage']}: {limit_text(worst)} ({len(done)} of {len(per_stage)} stage(s))"}


def non_darcy_check(fos, limits) -> dict:
    """The ``non_darcy`` check entry from the per-stage Forchheimer dicts."""
    return summary_check("non_darcy", fos, lambda s: s["fo_max"],
                         lambda s: f"Fo = {s['fo_max']:.3g} at the highest rate "
                                   f"{'>' if s['fo_max'] > limits['fo_limit'] else '<='} {limits['fo_limit']:g} "
                                   "(Zeng & Grigg 2006)")


def stabilisation_check(stabs, limits) -> dict:
    """The ``hold_stabilisation`` check entry from the per-stage stabilisation dicts."""
    return summary_check("hold_stabilisation", stabs, lambda s: abs(s["trend_percent_per_h"]),
                         lambda s: f"|trend| = {abs(s['trend_percent_per_h']):.3f} %/h over the last "
                                   f"{limits['stabilisation_window_h']:g} h "
                                   f"{'>' if abs(s['trend_percent_per_h']) > limits['stabilisation_limit'] else '<='} "
                                   f"{limits['stabilisation_limit']:g} %/h")


def stage_rng(specs, stage):
    """The Monte Carlo generator of one stage: seeded by (seed, stage), so a stage's result does not
    depend on the stages before it."""
    return np.random.default_rng([specs.seed, int(stage)]) if specs.method == "monte-carlo" else None


def augment_stages(ds, stages, config, *, method=None, rng=None):
    """Add :data:`UNCERTAINTY_COLUMNS` to ``stages``; returns ``(stages, qc_additions, checks)``.

    ``method``: "linear" (default, or the config's ``uncertainty.method``), "monte-carlo" or
    "off" (no propagation; beta and the trend are still computed).
    """
    specs = read_specs(config, method)
    if specs.method not in METHODS:
        from ..errors import ConfigError

        raise ConfigError(f"uncertainty.method = {specs.method!r}: expected one of {', '.join(METHODS)}")
    limits = thresholds(config)
    rows, budgets, fos, stabs = [], [], [], []
    for _, row in stages.iterrows():
        cols, entry, fo, stab = stage_row(ds, row, config, specs, limits, rng or stage_rng(specs, row["stage"]))
        rows.append(cols)
        budgets.append(entry)
        fos.append(fo)
        stabs.append(stab)
    stages = stages.copy()
    for c in UNCERTAINTY_COLUMNS:
        stages[c] = [r[c] for r in rows] if rows else []
    checks = [non_darcy_check(fos, limits), stabilisation_check(stabs, limits)]
    qc = {"uncertainty": {"method": specs.method, "coverage_factor": 2, "stages": budgets,
                          "specs": {k: getattr(specs, k) for k in Specs.__dataclass_fields__}},
          "forchheimer": fos, "stabilisation": stabs}
    return stages, qc, checks
