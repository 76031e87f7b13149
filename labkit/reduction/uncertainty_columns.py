"""The uncertainty stage columns: u, U95 and degrees of freedom of k, w and kWf, beta and the Darcy k of
the Forchheimer fit, the Forchheimer numbers and the conductivity trend, from :mod:`labkit.uncertainty`,
:mod:`labkit.reduction.forchheimer` and :mod:`labkit.reduction.trend`.

One provider, registered with :func:`~labkit.reduction.summary.register_stage_columns`; it runs
after the built-in ones (it needs ``kind`` and the window of the row). The per-stage budgets and
Forchheimer fits go to qc.json through the reduction context (``ctx["qc_sections"]``): keys
``uncertainty`` and ``forchheimer``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.constants import DARCY, HOUR, LAB_COLUMNS, VALIDATED_QUANTITIES
from labkit.errors import ConfigError
from labkit.fluids import viscosity_bias
from labkit.reduction.forchheimer import ForchheimerFit, stage_forchheimer
from labkit.reduction.levels import base_level_records, flow_level_labels
from labkit.reduction.qc.base import finding
from labkit.reduction.summary import HoldWindow, register_stage_columns
from labkit.reduction.trend import conductivity_trend, stabilisation
from labkit.uncertainty import METHODS, Specs, read_specs, stage_uncertainty, window_slice
from labkit.uncertainty.specs import _quantity
from labkit.uncertainty.stage import effective_viscosity_method, record_selector

__all__ = ["uncertainty_columns", "augment_stages", "stage_row", "thresholds", "UNCERTAINTY_COLUMNS",
           "non_darcy_check", "stabilisation_check", "base_rate_records", "base_rate_indices", "stage_rng"]

#: the contract columns stages.csv gains
UNCERTAINTY_COLUMNS = (
    "permeability_D_u", "permeability_D_U95", "permeability_D_dof", "width_mm_u", "width_mm_U95", "width_mm_dof",
    "conductivity_mDft_u", "conductivity_mDft_U95", "conductivity_mDft_dof", "beta_per_m", "beta_per_m_u", "forchheimer_number", "forchheimer_number_base",
    "darcy_permeability_D", "darcy_permeability_D_u", "beta_distinguishable", "conductivity_trend_percent_per_h",
    "conductivity_trend_percent_per_h_u", "conductivity_trend_last_percent_per_h",
    "conductivity_trend_last_percent_per_h_u", "stabilisation_status", "beta_per_m_U95", "beta_per_m_dof",
    "darcy_permeability_D_U95", "darcy_permeability_D_dof", "viscosity_bias_percent",
)


def thresholds(config) -> dict:
    """The check thresholds: Fo limit, stabilisation limit [%/h] and window [h] (``[uncertainty]``)."""
    sec = config.data.get("uncertainty", {})
    out = {"fo_limit": float(sec.get("forchheimer_number_limit", 0.11)),
           "stabilisation_limit": float(sec.get("stabilisation_limit_percent_per_h", 0.5))}
    raw = sec.get("stabilisation_window", "10 h")
    out["stabilisation_window_h"] = _quantity("uncertainty.stabilisation_window", raw, "h", "s", "[time]") / HOUR
    if out["fo_limit"] <= 0 or out["stabilisation_limit"] <= 0:
        raise ConfigError("uncertainty: forchheimer_number_limit and stabilisation_limit_percent_per_h are > 0")
    return out


def _forchheimer_row(ds, sl, config, fo_limit, window=None, specs=None):
    """The hold's Forchheimer fit; with ``specs`` (not method "off") its sensor budget too."""
    need = ("flow_rate", "differential_pressure", "temperature", "viscosity", "pack_width")
    if any(v not in ds for v in need):
        return ForchheimerFit(n_rates=0, reason="no flow rate, dp, temperature, viscosity or width channel")
    p = ds["pore_pressure_abs"].values[sl] if "pore_pressure_abs" in ds else \
        np.full(sl.stop - sl.start, config.si("fluid", "atmospheric_pressure"))
    attrs = ds["viscosity"].attrs
    salinity = float(attrs.get("salinity_wt_percent", config.get("fluid", "salinity_wt_percent")))
    propagate = specs is not None and specs.method != "off"
    return stage_forchheimer(
        ds["flow_rate"].values[sl], ds["differential_pressure"].values[sl], ds["temperature"].values[sl], p,
        ds["viscosity"].values[sl], ds["pack_width"].values[sl], flow_width=config.si("cell", "flow_width"),
        length=config.si("cell", "port_spacing"), salinity=salinity,
        gap_percent=config.get("multirate", "rate_gap_percent"),
        min_records=config.get("multirate", "min_records_per_rate"), fo_limit=fo_limit, window=window,
        specs=specs if propagate else None, viscosity_method=effective_viscosity_method(attrs),
        viscosity_rel=specs.viscosity_rel if propagate else None)


#: the note of a hold whose beta does not differ from zero (:func:`labkit.reduction.forchheimer.beta_is_distinguishable`)
NOT_DISTINGUISHABLE = ("beta is not distinguishable from zero (|beta| < t u, t = t_0.975(n_levels - 2), u the "
                       "regression's standard error): no measurable non-Darcy flow")


def viscosity_bias_percent(ds, sl, config) -> float:
    """The known bias [%] of the run's viscosity method against the reference
    (:func:`labkit.fluids.viscosity_bias`) at the window's mean temperature and absolute pore pressure;
    NaN without those or outside the reference grid. Reported whether or not the records were corrected."""
    if "viscosity" not in ds or "temperature" not in ds:
        return np.nan
    attrs = ds["viscosity"].attrs
    t = ds["temperature"].values[sl]
    p = ds["pore_pressure_abs"].values[sl] if "pore_pressure_abs" in ds else \
        np.full(t.shape, config.si("fluid", "atmospheric_pressure"))
    with np.errstate(invalid="ignore"):
        t_mean, p_mean = np.nanmean(t) if np.isfinite(t).any() else np.nan, \
            np.nanmean(p) if np.isfinite(p).any() else np.nan
    salinity = float(attrs.get("salinity_wt_percent", config.get("fluid", "salinity_wt_percent")))
    return float(100.0 * viscosity_bias(t_mean, p_mean, salinity, attrs.get("method", "reference-grid")))


def _level_settings(config):
    return config.get("multirate", "rate_gap_percent"), config.get("multirate", "min_records_per_rate")


def base_rate_indices(ds, sl, config, window=None):
    """Indices within the window ``sl`` of the records at the base flow rate (the level with the most
    records, :func:`labkit.reduction.levels.base_level_records`), None for a single-rate window.

    ``window``: the :class:`~labkit.reduction.summary.HoldWindow` whose window ``sl`` is (its flow
    levels are used)."""
    if window is not None:
        return window.base_rate()
    if "flow_rate" not in ds:
        return None
    gap, min_records = _level_settings(config)
    valid = np.isfinite(ds["permeability"].values[sl]) if "permeability" in ds else None
    return base_level_records(*flow_level_labels(ds["flow_rate"].values[sl], gap_percent=gap,
                                                 min_records=min_records), valid=valid)


def base_rate_records(ds, sl, config, window=None):
    """Time and conductivity of the window records at the base flow rate (:func:`base_rate_indices`):
    rate steps of a multi-rate sequence would otherwise read as a trend under non-Darcy flow."""
    t, kw = ds["time"].values[sl], ds["conductivity"].values[sl]
    base = record_selector(base_rate_indices(ds, sl, config, window))
    return (t, kw) if base is None else (t[base], kw[base])


def stage_row(ds, row, config, specs, limits, rng=None, window=None):
    """One stage: ``(columns, budget entry, Forchheimer dict, stabilisation dict)``; ``ds`` needs
    ``time`` and the per-record variables (``.values``, and ``.attrs`` of ``viscosity``).
    ``window``: the :class:`~labkit.reduction.summary.HoldWindow` of the row; its flow levels (found
    once a hold) are used where the row's averaging window is the hold's."""
    t = ds["time"].values
    sl = window_slice(t, row)
    if window is not None and sl != window.window:
        window = None
    cols, entry = {c: np.nan for c in UNCERTAINTY_COLUMNS}, {"stage": int(row["stage"])}
    if specs.method != "off":
        unc = stage_uncertainty(ds, row, config, specs, rng, base_rate_indices(ds, sl, config, window))
        if unc is not None:
            for q in VALIDATED_QUANTITIES:
                col = LAB_COLUMNS[q].column
                cols[f"{col}_u"], cols[f"{col}_U95"], cols[f"{col}_dof"] = unc[q].u, unc[q].U95, unc[q].dof
                entry[q] = unc[q].to_dict()
            entry.update({k: unc[k] for k in ("viscosity_method", "viscosity_u_percent", "dmu_dT_percent_per_K",
                                              "type_a", "viscosity_bias_corrected_from") if k in unc})
    cols["viscosity_bias_percent"] = viscosity_bias_percent(ds, sl, config)
    fit = _forchheimer_row(ds, sl, config, limits["fo_limit"], window, specs)
    cols.update(beta_per_m=fit.beta, beta_per_m_u=fit.beta_u, forchheimer_number=fit.fo_max,
                forchheimer_number_base=fit.fo_base, darcy_permeability_D=fit.darcy_permeability / DARCY,
                darcy_permeability_D_u=fit.darcy_permeability_u / DARCY,
                beta_distinguishable=np.nan if fit.beta_distinguishable is None else fit.beta_distinguishable,
                beta_per_m_U95=fit.beta_U95, beta_per_m_dof=fit.beta_dof,
                darcy_permeability_D_U95=fit.darcy_permeability_U95 / DARCY,
                darcy_permeability_D_dof=fit.darcy_permeability_dof)
    fo = fit.to_dict()
    if fit.beta_distinguishable is False:
        fo["note"] = NOT_DISTINGUISHABLE
    if "conductivity" in ds:
        tw, kw = base_rate_records(ds, sl, config, window)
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
    """A run-level check entry from per-stage entries: fail if any stage failed, the worst stage named."""
    done = [s for s in per_stage if s["status"] in ("pass", "fail")]
    if not done:
        reasons = "; ".join(f"stage {s['stage']}: {s.get('reason') or s.get('detail')}" for s in per_stage)
        return {"check": name, "status": "skipped", "detail": reasons or "no stage"}
    worst = max(done, key=measured)
    status = "fail" if any(s["status"] == "fail" for s in done) else "pass"
    return {"check": name, "status": status,
            "detail": f"worst stage {worst['stage']}: {limit_text(worst)} (stages checked: {len(done)} of {len(per_stage)})"}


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
    qc = {"uncertainty": {"method": specs.method, "coverage_probability": 0.95, "stages": budgets,
                          "specs": {k: getattr(specs, k) for k in Specs.__dataclass_fields__}},
          "forchheimer": fos, "stabilisation": stabs}
    return stages, qc, checks


@dataclass
class _Var:
    values: object
    attrs: dict


class _HoldRecords:
    """The hold's whole-run arrays seen the way :func:`labkit.uncertainty.stage_row` reads records."""

    def __init__(self, hold: HoldWindow):
        self.hold = hold
        ctx = hold.ctx
        self.viscosity_attrs = {"method": ctx.get("viscosity_method_used") or "reference-grid",
                                "salinity_wt_percent": float(ctx.get("salinity", hold.config.get(
                                    "fluid", "salinity_wt_percent")))}
        if ctx.get("viscosity_bias_corrected"):
            self.viscosity_attrs["bias_corrected_against"] = ctx["viscosity_bias_corrected"]["reference"]

    def __contains__(self, name):
        return name == "time" or name in self.hold.var

    def __getitem__(self, name):
        if name == "time":
            return _Var(self.hold.time, {})
        return _Var(self.hold.var[name], self.viscosity_attrs if name == "viscosity" else {})


def _setup(hold: HoldWindow):
    cache = hold.ctx.setdefault("_uncertainty", {})
    if "specs" not in cache:
        cache["specs"], cache["limits"] = read_specs(hold.config), thresholds(hold.config)
        sections = hold.ctx.setdefault("qc_sections", {})
        specs = cache["specs"]
        sections["uncertainty"] = {"method": specs.method, "coverage_probability": 0.95, "stages": [],
                                   "specs_si": {k: getattr(specs, k) for k in specs.__dataclass_fields__}}
        sections["forchheimer"] = []
        corrected = hold.ctx.get("viscosity_bias_corrected")
        sections["uncertainty"]["viscosity_bias_correction"] = (
            {"applied": True, **corrected} if corrected else
            {"applied": False, "method": hold.ctx.get("viscosity_method_used"),
             "detail": "the method's values as prescribed; viscosity_bias_percent in stages.csv gives its known bias"})
    return cache["specs"], cache["limits"], hold.ctx["qc_sections"]


@register_stage_columns
def uncertainty_columns(hold: HoldWindow) -> dict:
    """``permeability_D_u`` ... ``conductivity_trend_percent_per_h`` of one hold (NaN where not computed)."""
    specs, limits, sections = _setup(hold)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # hostile magnitudes: missing, below
        cols, entry, fo, _stab = stage_row(_HoldRecords(hold), hold.row, hold.config, specs, limits,
                                           stage_rng(specs, hold.stage), window=hold)
    cols = {k: (np.nan if isinstance(v, float) and not np.isfinite(v) and not (k.endswith("_dof") and v == np.inf)
                else v) for k, v in cols.items()}  # an infinite dof: Type B terms only
    hold.defer(lambda: (sections["uncertainty"]["stages"].append(entry), sections["forchheimer"].append(fo)))
    if fo.get("note"):
        hold.findings.append(finding("non_darcy", "info", hold.stage,
                                     f"hold {hold.stage}: beta = {fo['beta']:.3g} +/- {fo['beta_u']:.2g} 1/m (k = 1): "
                                     + NOT_DISTINGUISHABLE,
                                     value=fo["beta"]))
    return cols
