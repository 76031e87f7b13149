"""Stage columns of the uncertainty issue: u and U95 of k, w and kWf, beta and the Darcy k of the
Forchheimer fit, the Forchheimer numbers and the conductivity trend (see :mod:`labkit.uncertainty`).

One provider, registered with :func:`~labkit.reduction.summary.register_stage_columns`; it runs
after the built-in ones (it needs ``kind`` and the window of the row). The per-stage budgets and
Forchheimer fits go to qc.json through the reduction context (``ctx["qc_sections"]``): keys
``uncertainty`` and ``forchheimer``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .qc_base import finding
from .summary import HoldWindow, register_stage_columns

__all__ = ["uncertainty_columns"]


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

    def __contains__(self, name):
        return name == "time" or name in self.hold.var

    def __getitem__(self, name):
        if name == "time":
            return _Var(self.hold.time, {})
        return _Var(self.hold.var[name], self.viscosity_attrs if name == "viscosity" else {})


def _setup(hold: HoldWindow):
    from ..uncertainty import read_specs, thresholds

    cache = hold.ctx.setdefault("_uncertainty", {})
    if "specs" not in cache:
        cache["specs"], cache["limits"] = read_specs(hold.config), thresholds(hold.config)
        sections = hold.ctx.setdefault("qc_sections", {})
        specs = cache["specs"]
        sections["uncertainty"] = {"method": specs.method, "coverage_factor": 2, "stages": [],
                                   "specs_si": {k: getattr(specs, k) for k in specs.__dataclass_fields__}}
        sections["forchheimer"] = []
    return cache["specs"], cache["limits"], hold.ctx["qc_sections"]


def _rates_sorted(hold: HoldWindow):
    """The hold's sorted rates when the uncertainty's window is the hold's window (it always is when the
    row's window times are the hold's: :func:`labkit.uncertainty.window_slice`), else None."""
    from ..uncertainty import window_slice

    return hold.rates_sorted() if window_slice(hold.time, hold.row) == hold.window else None


@register_stage_columns
def uncertainty_columns(hold: HoldWindow) -> dict:
    """``permeability_D_u`` ... ``conductivity_trend_percent_per_h`` of one hold (NaN where not computed)."""
    from ..uncertainty import stage_rng, stage_row

    specs, limits, sections = _setup(hold)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # hostile magnitudes: missing, below
        cols, entry, fo, _stab = stage_row(_HoldRecords(hold), hold.row, hold.config, specs, limits,
                                           stage_rng(specs, hold.stage), rates_sorted=_rates_sorted(hold))
    cols = {k: (np.nan if isinstance(v, float) and not np.isfinite(v) else v) for k, v in cols.items()}
    hold.defer(lambda: (sections["uncertainty"]["stages"].append(entry), sections["forchheimer"].append(fo)))
    if fo.get("note"):
        hold.findings.append(finding("non_darcy", "info", hold.stage,
                                     f"hold {hold.stage}: beta = {fo['beta']:.3g} +/- {fo['beta_u']:.2g} 1/m (k = 1) "
                                     "is not distinguishable from zero (|beta| < 2 u): no measurable non-Darcy flow",
                                     value=fo["beta"]))
    return cols
