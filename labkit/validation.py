"""Comparing a processed run's stages with a model: differences, metrics, pass/fail.

Rules (thesis chapter 4.7.3, Tables 10-11)
------------------------------------------
* For each measured stage stress and each quantity (permeability, width,
  conductivity): the measured value, the model value, the absolute difference
  measured - model, and the relative difference (measured - model) / model,
  in percent: relative to the model, as the thesis does.
* Where the model has no point at the stage's stress (within ``match_psi``,
  default 25 psi), its curve is interpolated in stress: log-linearly for
  permeability and conductivity, linearly for width.  Stresses outside the
  model's range are never extrapolated: they are left out and listed in
  ``excluded`` with the reason.
* Summary per quantity: max |relative difference|, RMS relative difference,
  count, and pass when max |rel| <= tolerance (default 10 %; API RP 19D
  between-lab variance can reach 20 %, Richard et al. 2019).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["QUANTITIES", "Comparison", "compare", "stages_as_curve", "analytical_curve", "analytical_stress_grid",
           "DEFAULT_TOLERANCE"]

from .constants import DARCY, MD_FT, PSI

DEFAULT_TOLERANCE = 0.10

#: quantity -> (stages.csv column, factor lab unit -> SI, lab unit, log-interpolate)
QUANTITIES = {
    "permeability": ("permeability_D", DARCY, "D", True),
    "width": ("width_mm", 1e-3, "mm", False),
    "conductivity": ("conductivity_mDft", MD_FT, "mD*ft", True),
}


@dataclass
class Comparison:
    table: object  # pandas.DataFrame: the validation.csv rows
    summary: dict
    excluded: list = field(default_factory=list)
    model_name: str = ""
    model_attrs: dict = field(default_factory=dict)
    tolerance: float = DEFAULT_TOLERANCE

    @property
    def passed(self) -> bool:
        return all(s["pass"] for s in self.summary.values() if s["n"] > 0) and any(
            s["n"] > 0 for s in self.summary.values())


def _model_value(stress_pa, model_stress, model_values, log, match_pa):
    ok = np.isfinite(model_values)
    ms, mv = model_stress[ok], model_values[ok]
    if ms.size == 0:
        return np.nan, "model has no value for this quantity"
    near = np.abs(ms - stress_pa)
    i = int(np.argmin(near))
    if near[i] <= match_pa:
        return float(mv[i]), None
    if stress_pa < ms.min() or stress_pa > ms.max():
        return np.nan, (f"outside the model's stress range {ms.min() / PSI:.0f}-{ms.max() / PSI:.0f} psi "
                        "(not extrapolated)")
    if log:
        if np.any(mv <= 0):
            return np.nan, "model value <= 0 where log interpolation is needed"
        return float(np.exp(np.interp(stress_pa, ms, np.log(mv)))), "interpolated"
    return float(np.interp(stress_pa, ms, mv)), "interpolated"


def compare(stages, model, *, model_name="model", quantities=tuple(QUANTITIES), tolerance=DEFAULT_TOLERANCE,
            match_psi=25.0, stress_column="closure_stress_psi"):
    """Compare a stage table (lab units, as in stages.csv) with a model curve Dataset (SI)."""
    import pandas as pd

    rows, excluded = [], []
    model_stress = np.asarray(model["closure_stress"].values, dtype=float)
    for _, st in stages.iterrows():
        stress_psi = float(st[stress_column])
        for q in quantities:
            col, factor, unit, log = QUANTITIES[q]
            if col not in stages.columns or q not in model:
                continue
            measured = float(st[col]) if pd.notna(st[col]) else np.nan
            value, note = _model_value(stress_psi * PSI, model_stress, np.asarray(model[q].values, float), log,
                                       match_psi * PSI)
            if not np.isfinite(value) or not np.isfinite(measured):
                excluded.append({"closure_stress_psi": stress_psi, "quantity": q,
                                 "reason": note if not np.isfinite(value) else "no measured value"})
                continue
            model_lab = value / factor
            diff = measured - model_lab
            rel = 100.0 * diff / model_lab if model_lab != 0 else np.nan
            rows.append({"closure_stress_psi": stress_psi, "quantity": q, "measured": measured, "model": model_lab,
                         "abs_diff": diff, "rel_diff_percent": rel, "unit": unit,
                         "stage": int(st["stage"]) if "stage" in stages.columns else None,
                         "interpolated": note == "interpolated",
                         "within_tolerance": bool(np.isfinite(rel) and abs(rel) <= 100 * tolerance)})
    columns = ["closure_stress_psi", "quantity", "measured", "model", "abs_diff", "rel_diff_percent", "unit",
               "stage", "interpolated", "within_tolerance"]
    table = pd.DataFrame(rows, columns=columns)
    summary = {}
    for q in quantities:
        sub = table[table["quantity"] == q]["rel_diff_percent"].to_numpy(dtype=float)
        sub = sub[np.isfinite(sub)]
        if sub.size:
            mx, rms = float(np.max(np.abs(sub))), float(np.sqrt(np.mean(sub**2)))
        else:
            mx = rms = float("nan")
        summary[q] = {"n": int(sub.size), "max_abs_rel_diff_percent": mx, "rms_rel_diff_percent": rms,
                      "pass": bool(sub.size > 0 and mx <= 100 * tolerance)}
    return Comparison(table, summary, excluded, model_name, dict(model.attrs), tolerance)


def stages_as_curve(stages, provenance=None, test_only=False):
    """A stage table as a model-curve Dataset (e.g. to compare two runs)."""
    from .models.datasets import curve_from_table

    st = stages[stages["kind"] == "test"] if test_only and "kind" in stages.columns else stages
    rows = [{"closure_stress_psi": r["closure_stress_psi"], **{c: r[c] for c in
             ("permeability_D", "width_mm", "conductivity_mDft") if c in st.columns}} for _, r in st.iterrows()]
    return curve_from_table(rows, provenance or {"method": "labkit run", "source": "stages"})


def analytical_stress_grid(stages, n=61, at_least_psi=12000.0):
    """Stresses [psi] to draw the analytical model at: a regular grid from 0 plus every stage's stress."""
    top = max(at_least_psi, float(stages["closure_stress_psi"].max()) if len(stages) else at_least_psi)
    return np.unique(np.concatenate([np.linspace(0.0, top, n), stages["closure_stress_psi"].to_numpy(float)]))


def analytical_curve(stress_psi, params: dict):
    """The Li et al. (2015) multi-layer model at the given stresses, as a model-curve Dataset.

    ``params`` (quantities or numbers in the units shown): proppant_diameter [mm],
    initial_width [mm], proppant_modulus [MPa], formation_modulus [MPa], proppant_poisson,
    formation_poisson, formation_thickness [mm], distance_coefficient.
    """
    import xarray as xr

    from .models import li2015
    from .units import ureg

    def q(name, unit):
        v = params[name]
        return v if isinstance(v, ureg.Quantity) else ureg.Quantity(float(v), unit)

    stress = np.asarray(stress_psi, dtype=float)
    res = li2015.multilayer(
        ureg.Quantity(stress, "psi"), q("proppant_diameter", "mm"), q("initial_width", "mm"),
        q("proppant_modulus", "MPa"), q("formation_modulus", "MPa"), float(params.get("proppant_poisson", 0.25)),
        float(params.get("formation_poisson", 0.22)), q("formation_thickness", "mm") if "formation_thickness"
        in params else ureg.Quantity(20.0, "mm"), float(params.get("distance_coefficient", 1.0)))
    ds = xr.Dataset(
        {v: ("closure_stress", np.atleast_1d(res[v].values), {"units": res[v].attrs.get("units", "1")})
         for v in ("permeability", "width", "conductivity", "porosity")},
        coords={"closure_stress": ("closure_stress", np.atleast_1d(stress) * PSI, {"units": "Pa"})})
    ds["closed"] = ("closure_stress", np.atleast_1d(res["closed"].values))
    ds.attrs.update(labkit_format="labkit-model-curve/1", method="analytical, Li et al. (2015) multi-layer",
                    software="labkit.models.li2015", source="thesis chapter 3, Eq. 17-27",
                    **{f"param_{k}": str(v) for k, v in params.items()})
    return ds.sortby("closure_stress")
