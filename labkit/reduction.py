"""From raw channels to permeability, conductivity, stages and QC findings.

Physics as small functions (quantities in, quantities out, unit-checked) over
unit-free kernels that work on whole SI arrays; then :func:`reduce_records`,
an orchestrating chain that runs only the steps the requested outputs need and
prefers measured channels over derived ones (pvlib's ModelChain pattern).

Equations
---------
* net closure stress: sigma = p_closure - p_pore   (both gauge or both absolute)
* pack width per sensor: w_i = reading_i - zero_offset_i; w = (w_1 + w_2) / 2;
  optional core-compression correction: w += 2 t sigma / E_core
* Darcy (thesis Eq. 53): k = Q mu L / (A dp), A = w x flow width
  [m^3/s * Pa s * m / (m^2 * Pa) = m^2]; 1 D = 9.869233e-13 m^2
* conductivity: k w [m^3]; 1 mD ft = 3.008142e-16 m^3

A differential pressure at or below the transducer resolution, or <= 0, gives
a missing (NaN) permeability and a QC flag: never an infinite or negative value.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .units import check_units, ureg

__all__ = [
    "net_closure_stress",
    "pack_width",
    "darcy_permeability",
    "fracture_conductivity",
    "detect_stages",
    "reduce_records",
    "summarise_stages",
    "quality_checks",
    "multirate_fit",
    "ReductionResult",
    "reduce_run",
    "FLAGS",
    "STEPS",
]

from .constants import DARCY, HOUR, MD_FT, PSI

#: Bits of the per-record ``qc_flags`` variable (CF flag_masks/flag_meanings).
FLAGS = {
    "dp_at_or_below_resolution": 1,
    "width_sensors_disagree": 2,
    "temperature_off_hold_median": 4,
    "pore_pressure_out_of_range": 8,
    "not_in_hold": 16,
    "missing_input": 32,
}


# ------------------------------------------------------------ physics API
@check_units(closure_pressure="[pressure]", pore_pressure="[pressure]")
def net_closure_stress(closure_pressure, pore_pressure):
    """Net closure stress sigma = p_closure - p_pore (same reference for both)."""
    return (closure_pressure - pore_pressure).to("psi")


@check_units(reading="[length]", zero_offset="[length]")
def pack_width(reading, zero_offset):
    """Pack width from a width-sensor reading: w = reading - zero offset."""
    return (reading - zero_offset).to("mm")


def _darcy_kernel(q, mu, length, area, dp, dp_resolution=0.0):
    """k [m^2] = q mu L / (A dp); NaN where dp <= max(resolution, 0) or A <= 0."""
    q, mu, area, dp = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (q, mu, area, dp)))
    valid = np.isfinite(dp) & (dp > max(float(dp_resolution), 0.0)) & (area > 0)
    out = np.full(dp.shape, np.nan)
    np.divide(q * mu * length, area * dp, out=out, where=valid)
    return out


@check_units(flow_rate="[volume]/[time]", viscosity="[pressure]*[time]", length="[length]",
             area="[area]", differential_pressure="[pressure]", resolution="[pressure]")
def darcy_permeability(flow_rate, viscosity, length, area, differential_pressure, resolution=None):
    """Darcy permeability k = Q mu L / (A dp) (thesis Eq. 53).

    Parameters
    ----------
    flow_rate : [volume]/[time];  viscosity : [pressure]*[time];  length : [length]
        (port spacing);  area : [area] (width x flow width);
    differential_pressure : [pressure];  resolution : [pressure], optional
        At or below it (and for dp <= 0) the result is NaN.

    Returns
    -------
    Quantity in darcy.

    Example: Q = 2.2 ml/min, mu = 1 cP, L = 5 in, A = 1.80245 cm^2, dp = 0.50 mbar
    gives 523.6 D (the lab printed 534.0 D from unrounded inputs; see the tests).
    """
    res = 0.0 if resolution is None else resolution.to("Pa").magnitude
    k = _darcy_kernel(
        flow_rate.to("m**3/s").magnitude,
        viscosity.to("Pa*s").magnitude,
        length.to("m").magnitude,
        area.to("m**2").magnitude,
        differential_pressure.to("Pa").magnitude,
        res,
    )
    return ureg.Quantity(k if k.ndim else float(k), "m**2").to("darcy")


@check_units(permeability="[area]", width="[length]")
def fracture_conductivity(permeability, width):
    """Fracture conductivity k w, in mD ft (e.g. 564.2 D x 4.700 mm = 8,700 mD ft)."""
    return (permeability * width).to("millidarcy*foot")


# --------------------------------------------------------------- the chain
def _step_closure_stress(ds, cfg, ctx):
    cp, pp = ds["closure_pressure"], ds["pore_pressure"]
    ref_c = cp.attrs.get("pressure_reference", "gauge")
    ref_p = pp.attrs.get("pressure_reference", "gauge")
    atm = cfg.si("fluid", "atmospheric_pressure")
    c = cp.values + (atm if ref_c == "gauge" else 0.0)
    p = pp.values + (atm if ref_p == "gauge" else 0.0)
    return {"closure_stress": (c - p, {"units": "Pa", "long_name": "net closure stress",
                                       "derived": "closure_pressure - pore_pressure"})}


def _width_from_sensor(side):
    def step(ds, cfg, ctx):
        offset = cfg.si("width_sensors", f"zero_offset_{side}")
        w = ds[f"lvdt_{side}"].values - offset
        return {f"width_{side}": (w, {"units": "m", "long_name": f"pack width, sensor {side}",
                                      "derived": f"lvdt_{side} - zero_offset_{side} ({offset * 1e3:g} mm)"})}

    return step


def _step_width(ds, cfg, ctx):
    have = [f"width_{i}" for i in (1, 2) if f"width_{i}" in ds]
    w = np.nanmean(np.stack([ds[h].values for h in have]), axis=0) if len(have) == 2 else ds[have[0]].values
    if len(have) == 1:
        ctx["notes"].append(f"only {have[0]} present: the pack width is that one sensor")
    return {"width": (w, {"units": "m", "long_name": "mean pack width", "derived": ", ".join(have)})}


def _step_width_corrected(ds, cfg, ctx):
    w = ds["width"].values
    if cfg.get("cores", "compression_correction"):
        t, e = cfg.si("cores", "thickness"), cfg.si("cores", "youngs_modulus")
        sigma = np.clip(ds["closure_stress"].values, 0, None)
        w = w + 2.0 * t * sigma / e
        return {"pack_width": (w, {"units": "m", "long_name": "pack width corrected for core compression",
                                   "derived": "width + 2 t sigma / E_core"})}
    return {"pack_width": (w, {"units": "m", "long_name": "pack width used for area and conductivity",
                               "derived": "width"})}


def _step_pore_pressure_abs(ds, cfg, ctx):
    atm = cfg.si("fluid", "atmospheric_pressure")
    if "pore_pressure" not in ds:
        ctx["notes"].append("no pore pressure channel: viscosity evaluated at atmospheric pressure")
        return {"pore_pressure_abs": (np.full(ds.sizes["time"], atm), {"units": "Pa",
                                      "long_name": "absolute pore pressure (assumed atmospheric)"})}
    pp = ds["pore_pressure"]
    gauge = pp.attrs.get("pressure_reference", "gauge") == "gauge"
    return {"pore_pressure_abs": (pp.values + (atm if gauge else 0.0),
                                  {"units": "Pa", "long_name": "absolute pore pressure",
                                   "derived": "pore_pressure + atmospheric" if gauge else "pore_pressure"})}


def _step_viscosity(ds, cfg, ctx):
    from .fluids import FluidRangeWarning, viscosity_kernel

    method = ctx.get("viscosity_method") or cfg.get("fluid", "viscosity_method")
    salinity = ctx.get("salinity", cfg.get("fluid", "salinity_wt_percent"))
    t_k, p_pa = ds["temperature"].values, ds["pore_pressure_abs"].values
    if method == "auto":
        # a few records outside every method's range (a sensor spike, a 350 degC glitch) must not
        # sink the run: their viscosity, hence permeability, is missing and reported
        from .fluids import MD_T_MAX, MD_T_MIN

        with np.errstate(invalid="ignore"):
            outside = np.isfinite(t_k) & ((t_k < MD_T_MIN) | (t_k > MD_T_MAX)) | (np.isfinite(p_pa) & (p_pa < 0))
        if outside.any():
            ctx["notes"].append(f"viscosity missing for {int(outside.sum())} record(s) with temperature outside "
                                "0-350 degC or negative absolute pressure")
            ctx.setdefault("warnings", []).append(("viscosity_range", int(outside.sum()), outside))
            t_k = np.where(outside, np.nan, t_k)
            p_pa = np.where(outside, np.nan, p_pa)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FluidRangeWarning)
        mu, used = viscosity_kernel(t_k, p_pa, salinity, method)
    for w in caught:
        ctx["notes"].append(f"viscosity: {w.message}")
    ctx["viscosity_method_used"] = used
    return {"viscosity": (mu, {"units": "Pa s", "long_name": "brine viscosity", "method": used,
                               "requested_method": method, "salinity_wt_percent": float(salinity)})}


def _step_permeability(ds, cfg, ctx):
    area = ds["pack_width"].values * cfg.si("cell", "flow_width")
    k = _darcy_kernel(ds["flow_rate"].values, ds["viscosity"].values, cfg.si("cell", "port_spacing"),
                      area, ds["differential_pressure"].values,
                      cfg.si("qc", "differential_pressure_resolution"))
    return {"permeability": (k, {"units": "m2", "long_name": "Darcy permeability of the pack",
                                 "derived": "flow_rate viscosity port_spacing / (pack_width flow_width dp)"})}


def _step_conductivity(ds, cfg, ctx):
    return {"conductivity": (ds["permeability"].values * ds["pack_width"].values,
                             {"units": "m3", "long_name": "fracture conductivity k w"})}


#: name -> (required variables, provided variables, function).  A step whose
#: outputs are already in the data (measured) is skipped.
STEPS = {
    "closure_stress": (("closure_pressure", "pore_pressure"), ("closure_stress",), _step_closure_stress),
    "width_1": (("lvdt_1",), ("width_1",), _width_from_sensor(1)),
    "width_2": (("lvdt_2",), ("width_2",), _width_from_sensor(2)),
    "width": ((("width_1", "width_2"),), ("width",), _step_width),
    "pack_width": (("width",), ("pack_width",), _step_width_corrected),
    "pore_pressure_abs": ((), ("pore_pressure_abs",), _step_pore_pressure_abs),
    "viscosity": (("temperature", "pore_pressure_abs"), ("viscosity",), _step_viscosity),
    "permeability": (("flow_rate", "viscosity", "pack_width", "differential_pressure"), ("permeability",),
                     _step_permeability),
    "conductivity": (("permeability", "pack_width"), ("conductivity",), _step_conductivity),
}
_PROVIDER = {out: name for name, (_, outs, _) in STEPS.items() for out in outs}


def _plan(ds_vars: set, targets, plan: list, missing: list, trail=()):
    for target in targets:
        if isinstance(target, tuple):  # any of the alternatives
            present = [t for t in target if t in ds_vars or t in _PROVIDER]
            ok_any = False
            for t in present:
                sub_missing: list = []
                _plan(ds_vars, [t], plan, sub_missing, trail)
                ok_any = ok_any or not sub_missing
            if not ok_any:
                missing.append(" or ".join(target))
            continue
        if target in ds_vars or target in plan:
            continue
        step = _PROVIDER.get(target)
        if step is None:
            missing.append(target if not trail else f"{target} (for {trail[-1]})")
            continue
        if step in plan:
            continue
        req, _, _ = STEPS[step]
        before = len(missing)
        _plan(ds_vars, req, plan, missing, trail + (target,))
        if len(missing) == before:
            plan.append(step)
            ds_vars = ds_vars | set(STEPS[step][1])


def plan_steps(available, targets):
    """Steps (in order) that produce ``targets`` from ``available`` variables, and what is missing."""
    plan: list[str] = []
    missing: list[str] = []
    _plan(set(available), list(targets), plan, missing)
    return plan, missing


def reduce_records(ds, config, targets=("conductivity",), viscosity_method=None, salinity=None, source=None):
    """Add the derived per-record variables that ``targets`` need; returns ``(ds, context)``.

    The lab's own ``permeability``/``conductivity`` columns are renamed
    ``permeability_lab``/``conductivity_lab`` first (kept for cross-checks).
    Raises :class:`labkit.io.IngestError` naming the missing channels.
    """
    from .io import IngestError

    ds = ds.rename({k: f"{k}_lab" for k in ("permeability", "conductivity") if k in ds})
    ctx = {"notes": [], "viscosity_method": viscosity_method}
    if salinity is not None:
        ctx["salinity"] = salinity
    plan, missing = plan_steps(ds.data_vars, targets)
    if missing:
        found = sorted(k for k in ds.data_vars if k != "source_line")
        raise IngestError(
            "missing channel(s): " + "; ".join(dict.fromkeys(missing)),
            file=source or ds.attrs.get("source"),
            expected=f"columns for them (found: {', '.join(found) or 'none'}); rename the headers or pass --column-map",
        )
    for step in plan:
        new = STEPS[step][2](ds, config, ctx)
        for name, (values, attrs) in new.items():
            ds[name] = ("time", np.asarray(values, dtype=float), attrs)
    ctx["steps"] = plan
    return ds, ctx


# ----------------------------------------------------------------- stages
@dataclass
class Segment:
    kind: str  # "hold" | "ramp"
    start: int  # index into the (time-sorted) arrays, inclusive
    stop: int  # exclusive
    t_start: float
    t_end: float


def _centred_rate(t, s, window):
    left = np.searchsorted(t, t - window / 2, side="left")
    right = np.searchsorted(t, t + window / 2, side="right") - 1
    dt = t[right] - t[left]
    rate = np.zeros_like(s)
    np.divide(s[right] - s[left], dt, out=rate, where=dt > 0)
    return rate


def _runs(mask):
    """Start/stop indices of the runs of True in a boolean array."""
    m = np.concatenate([[False], mask, [False]])
    d = np.diff(m.astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def detect_stages(time_s, stress_pa, *, rate_window=300.0, ramp_rate_threshold=20 * PSI / 60,
                  min_hold=1800.0):
    """Split a log into holds and ramps from the net closure stress.

    A record belongs to a ramp where the stress rate over a centred window of
    ``rate_window`` seconds exceeds ``ramp_rate_threshold`` [Pa/s].  Level
    stretches shorter than ``min_hold`` [s] are part of the ramp around them.
    Returns a list of :class:`Segment` in time order (times must be sorted).
    """
    t = np.asarray(time_s, dtype=float)
    s = np.asarray(stress_pa, dtype=float)
    if t.size == 0:
        return []
    finite = np.isfinite(s)
    if not finite.any():
        return []
    if not finite.all():
        s = np.interp(t, t[finite], s[finite])
    rate = _centred_rate(t, s, rate_window)
    level = np.abs(rate) <= ramp_rate_threshold
    starts, stops = _runs(level)
    holds = [(a, b) for a, b in zip(starts, stops) if t[b - 1] - t[a] >= min_hold]
    segments: list[Segment] = []
    pos = 0
    for a, b in holds:
        if a > pos:
            segments.append(Segment("ramp", pos, a, t[pos], t[a - 1]))
        segments.append(Segment("hold", a, b, t[a], t[b - 1]))
        pos = b
    if pos < t.size:
        segments.append(Segment("ramp", pos, t.size, t[pos], t[-1]))
    return segments


def _nan_stats(x):
    x = x[np.isfinite(x)]
    if x.size == 0:
        return np.nan, np.nan, 0
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else 0.0, int(x.size)


def multirate_fit(flow_rate, differential_pressure, *, gap_percent=5.0, min_records_per_rate=5):
    """Least-squares dp = a + b Q over records at two or more distinct flow levels.

    Flow levels are found by sorting the rates and splitting where consecutive
    rates differ by more than ``gap_percent`` of the median rate; levels with
    fewer than ``min_records_per_rate`` records are left out.  Returns None
    with fewer than two levels, else a dict: slope [Pa/(m^3/s)], intercept [Pa],
    r2, n_rates, levels (mean rate of each level [m^3/s]), n.
    """
    q = np.asarray(flow_rate, dtype=float)
    dp = np.asarray(differential_pressure, dtype=float)
    ok = np.isfinite(q) & np.isfinite(dp) & (q > 0)
    q, dp = q[ok], dp[ok]
    if q.size < 2 * min_records_per_rate:
        return None
    order = np.argsort(q)
    qs = q[order]
    cuts = np.flatnonzero(np.diff(qs) > gap_percent / 100.0 * np.median(qs)) + 1
    groups = np.split(order, cuts)
    groups = [g for g in groups if g.size >= min_records_per_rate]
    if len(groups) < 2:
        return None
    idx = np.concatenate(groups)
    x, y = q[idx], dp[idx]
    xm, ym = x.mean(), y.mean()
    sxx = np.sum((x - xm) ** 2)
    slope = np.sum((x - xm) * (y - ym)) / sxx
    intercept = ym - slope * xm
    resid = y - (intercept + slope * x)
    sst = np.sum((y - ym) ** 2)
    r2 = 1.0 - np.sum(resid**2) / sst if sst > 0 else np.nan
    return {"slope": float(slope), "intercept": float(intercept), "r2": float(r2), "n_rates": len(groups),
            "levels": [float(q[g].mean()) for g in groups], "n": int(idx.size), "mean_dp": float(ym)}


def _window(seg: Segment, t, cfg):
    skip = cfg.si("averaging", "skip_start")
    length = cfg.si("averaging", "window_length")
    w0 = seg.t_start + skip
    w1 = seg.t_end if length is None else min(seg.t_end, w0 + length)
    a = seg.start + int(np.searchsorted(t[seg.start:seg.stop], w0, side="left"))
    b = seg.start + int(np.searchsorted(t[seg.start:seg.stop], w1, side="right"))
    return a, b


def summarise_stages(ds, segments, config, ctx=None):
    """One row per hold: window statistics in lab units and the multi-rate fit.

    Returns ``(pandas.DataFrame, list_of_findings)``.
    """
    import pandas as pd

    t = ds["time"].values
    findings = []
    rows = []
    holds = [s for s in segments if s.kind == "hold"]
    min_records = config.get("averaging", "min_records")
    cond_below = config.si("stages", "conditioning_below")
    flow_width = config.si("cell", "flow_width")
    length = config.si("cell", "port_spacing")
    var = {k: ds[k].values for k in ("closure_stress", "temperature", "viscosity", "pack_width", "width_1",
                                      "width_2", "pore_pressure", "flow_rate", "differential_pressure",
                                      "permeability", "conductivity", "permeability_lab") if k in ds}
    for n, seg in enumerate(holds, start=1):
        a, b = _window(seg, t, config)
        if b - a < min_records:
            a, b = seg.start + (seg.stop - seg.start) // 2, seg.stop
            findings.append(_finding("averaging_window", "info", n,
                                     f"hold {n} is too short for the configured window; its second half "
                                     f"({b - a} records) is averaged instead"))
        sl = slice(a, b)
        stress_mean, stress_std, _ = _nan_stats(var["closure_stress"][sl])
        row = {
            "stage": n,
            "kind": "conditioning" if stress_mean < cond_below else "test",
            "closure_stress_psi": stress_mean / PSI,
            "closure_stress_psi_std": stress_std / PSI,
            "start_h": seg.t_start / HOUR,
            "end_h": seg.t_end / HOUR,
            "hold_hours": (seg.t_end - seg.t_start) / HOUR,
            "window_start_h": t[a] / HOUR,
            "window_end_h": t[b - 1] / HOUR,
        }

        def put(name, key, scale, offset=0.0):
            if key not in var:
                row[name], row[f"{name}_std"] = np.nan, np.nan
                return
            m, s, _ = _nan_stats(var[key][sl])
            row[name] = m / scale - offset
            row[f"{name}_std"] = s / scale

        put("temperature_C", "temperature", 1.0, 273.15)
        put("pore_pressure_psi", "pore_pressure", PSI)
        put("viscosity_cP", "viscosity", 1e-3)
        put("width_mm", "pack_width", 1e-3)
        put("width_1_mm", "width_1", 1e-3)
        put("width_2_mm", "width_2", 1e-3)
        put("flow_rate_ml_min", "flow_rate", 1e-6 / 60)
        put("differential_pressure_kPa", "differential_pressure", 1e3)
        put("permeability_D", "permeability", DARCY)
        put("conductivity_mDft", "conductivity", MD_FT)
        if "permeability_lab" in var:
            put("permeability_lab_D", "permeability_lab", DARCY)
        row["n_records"] = int(b - a)
        row["n_valid"] = int(np.count_nonzero(np.isfinite(var["permeability"][sl]))) if "permeability" in var else 0
        fit = None
        if "flow_rate" in var and "differential_pressure" in var:
            fit = multirate_fit(var["flow_rate"][sl], var["differential_pressure"][sl],
                                gap_percent=config.get("multirate", "rate_gap_percent"),
                                min_records_per_rate=config.get("multirate", "min_records_per_rate"))
        if fit is not None and fit["slope"] > 0 and "viscosity" in var:
            mu = np.nanmean(var["viscosity"][sl])
            w = np.nanmean(var["pack_width"][sl])
            k_fit = mu * length / (w * flow_width * fit["slope"])
            row.update(multirate_n_rates=fit["n_rates"], multirate_permeability_D=k_fit / DARCY,
                       multirate_conductivity_mDft=k_fit * w / MD_FT, multirate_r2=fit["r2"],
                       multirate_intercept_fraction=fit["intercept"] / fit["mean_dp"])
        else:
            row.update(multirate_n_rates=0 if fit is None else fit["n_rates"], multirate_permeability_D=np.nan,
                       multirate_conductivity_mDft=np.nan, multirate_r2=np.nan,
                       multirate_intercept_fraction=np.nan)
        rows.append(row)
    columns = ["stage", "kind", "closure_stress_psi", "hold_hours", "temperature_C", "viscosity_cP", "width_mm",
               "permeability_D", "conductivity_mDft", "n_records"]
    frame = pd.DataFrame(rows)
    if frame.empty:
        frame = pd.DataFrame(columns=columns)
    else:
        rest = [c for c in frame.columns if c not in columns]
        frame = frame[columns + rest]
    return frame, findings


# --------------------------------------------------------------------- QC
def _finding(check, severity, stage, message, **extra):
    f = {"check": check, "severity": severity, "stage": stage, "message": message}
    f.update({k: v for k, v in extra.items() if v is not None})
    return f


def _first_line(ds, mask):
    idx = np.flatnonzero(mask)
    if idx.size == 0 or "source_line" not in ds:
        return None
    return int(ds["source_line"].values[idx[0]])


def quality_checks(ds, segments, stages, config):
    """QC against API RP 19D / ISO 13503-5; returns ``(checks, findings, flags)``.

    ``checks`` lists every check performed with ``status`` pass/fail/skipped,
    ``findings`` the problems (never raised), ``flags`` the per-record bitmask.
    """
    t = ds["time"].values
    n = t.size
    flags = np.zeros(n, dtype=np.int32)
    checks, findings = [], []

    def check(name, status, detail):
        checks.append({"check": name, "status": status, "detail": detail})

    holds = [s for s in segments if s.kind == "hold"]
    in_hold = np.zeros(n, dtype=bool)
    for s in holds:
        in_hold[s.start:s.stop] = True
    flags[~in_hold] |= FLAGS["not_in_hold"]

    # ramp rates (between holds only: the ramp before the first and after the last hold are partial)
    nominal = config.si("qc", "ramp_rate")
    tol = config.get("qc", "ramp_rate_tolerance_percent") / 100.0
    window = config.si("stages", "rate_window")
    stress = ds["closure_stress"].values
    n_ramps = 0
    ramp_info = []
    for i, seg in enumerate(segments):
        if seg.kind != "ramp" or i == 0 or i == len(segments) - 1:
            continue
        a = seg.start + int(np.searchsorted(t[seg.start:seg.stop], seg.t_start + window, "left"))
        b = seg.start + int(np.searchsorted(t[seg.start:seg.stop], seg.t_end - window, "right"))
        if b - a < 3:
            a, b = seg.start, seg.stop
        x, y = t[a:b], stress[a:b]
        ok = np.isfinite(y)
        if ok.sum() < 3:
            continue
        rate = float(np.polyfit(x[ok], y[ok], 1)[0])
        n_ramps += 1
        ramp_info.append({"from_h": seg.t_start / HOUR, "to_h": seg.t_end / HOUR, "rate_psi_min": rate * 60 / PSI})
        if abs(abs(rate) - nominal) > tol * nominal:
            findings.append(_finding("ramp_rate", "warning", None,
                                     f"ramp at {seg.t_start / HOUR:.2f}-{seg.t_end / HOUR:.2f} h runs at "
                                     f"{abs(rate) * 60 / PSI:.1f} psi/min; expected {nominal * 60 / PSI:g} "
                                     f"psi/min +/- {tol * 100:g} %", value=abs(rate) * 60 / PSI,
                                     first_line=_first_line(ds, np.arange(n) == seg.start)))
    check("ramp_rate", "skipped" if n_ramps == 0 else
          ("fail" if any(f["check"] == "ramp_rate" for f in findings) else "pass"),
          f"{n_ramps} ramp(s) between holds")

    # hold durations (test stages only)
    hold_nominal, hold_tol = config.si("qc", "hold_duration"), config.si("qc", "hold_duration_tolerance")
    bad = 0
    for _, row in stages.iterrows():
        if row["kind"] != "test":
            continue
        if abs(row["hold_hours"] * HOUR - hold_nominal) > hold_tol:
            bad += 1
            findings.append(_finding("hold_duration", "warning", int(row["stage"]),
                                     f"hold {int(row['stage'])} at {row['closure_stress_psi']:.0f} psi lasts "
                                     f"{row['hold_hours']:.2f} h; expected {hold_nominal / HOUR:g} +/- "
                                     f"{hold_tol / HOUR:g} h", value=float(row["hold_hours"])))
    n_test = int((stages["kind"] == "test").sum()) if len(stages) else 0
    check("hold_duration", "skipped" if n_test == 0 else ("fail" if bad else "pass"), f"{n_test} test hold(s)")

    # temperature within +/- tol of each hold's median
    if "temperature" in ds:
        T = ds["temperature"].values
        ttol = config.si("qc", "temperature_tolerance")
        bad = 0
        for k, seg in enumerate(holds, start=1):
            seg_t = T[seg.start:seg.stop]
            med = np.nanmedian(seg_t) if np.isfinite(seg_t).any() else np.nan
            off = np.abs(seg_t - med) > ttol
            if off.any():
                bad += 1
                flags[seg.start:seg.stop][off] |= FLAGS["temperature_off_hold_median"]
                findings.append(_finding("temperature", "warning", k,
                                         f"hold {k}: {int(off.sum())} record(s) more than {ttol:g} K from the "
                                         f"hold median {med - 273.15:.2f} degC (worst "
                                         f"{np.nanmax(np.abs(seg_t - med)):.2f} K)", records=int(off.sum()),
                                         first_line=_first_line(ds[dict(time=slice(seg.start, seg.stop))], off)))
        check("temperature", "fail" if bad else "pass", f"+/- {ttol:g} K of each hold median")
    else:
        check("temperature", "skipped", "no temperature channel")

    # back pressure 300-500 psi (gauge)
    if "pore_pressure" in ds:
        pp = ds["pore_pressure"].values
        if ds["pore_pressure"].attrs.get("pressure_reference") == "absolute":
            pp = pp - config.si("fluid", "atmospheric_pressure")
        lo, hi = config.si("qc", "pore_pressure_min"), config.si("qc", "pore_pressure_max")
        out = np.isfinite(pp) & ((pp < lo) | (pp > hi))
        flags[out] |= FLAGS["pore_pressure_out_of_range"]
        if out.any():
            findings.append(_finding("pore_pressure", "warning", None,
                                     f"{int(out.sum())} record(s) with back pressure outside "
                                     f"{lo / PSI:g}-{hi / PSI:g} psi gauge (range {np.nanmin(pp) / PSI:.0f}-"
                                     f"{np.nanmax(pp) / PSI:.0f} psi)", records=int(out.sum()),
                                     first_line=_first_line(ds, out)))
        check("pore_pressure", "fail" if out.any() else "pass", f"{lo / PSI:g}-{hi / PSI:g} psi gauge")
    else:
        check("pore_pressure", "skipped", "no pore pressure channel")

    # width sensors disagreeing
    if "width_1" in ds and "width_2" in ds:
        wtol = config.si("width_sensors", "disagreement_tolerance")
        diff = np.abs(ds["width_1"].values - ds["width_2"].values)
        off = np.isfinite(diff) & (diff > wtol)
        flags[off] |= FLAGS["width_sensors_disagree"]
        if off.any():
            findings.append(_finding("width_sensors", "warning", None,
                                     f"{int(off.sum())} record(s) where the width sensors differ by more than "
                                     f"{wtol * 1e3:g} mm (worst {np.nanmax(diff) * 1e3:.3f} mm)",
                                     records=int(off.sum()), first_line=_first_line(ds, off)))
        check("width_sensors", "fail" if off.any() else "pass", f"|w1 - w2| <= {wtol * 1e3:g} mm")
    else:
        check("width_sensors", "skipped", "fewer than two width sensors")

    # differential pressure at or below resolution
    if "differential_pressure" in ds:
        res = config.si("qc", "differential_pressure_resolution")
        dp = ds["differential_pressure"].values
        low = np.isfinite(dp) & (dp <= res)
        flags[low] |= FLAGS["dp_at_or_below_resolution"]
        if low.any():
            findings.append(_finding("differential_pressure", "warning", None,
                                     f"{int(low.sum())} record(s) with dp at or below the resolution "
                                     f"{res / 1e3:g} kPa: their permeability is missing", records=int(low.sum()),
                                     first_line=_first_line(ds, low)))
        check("differential_pressure", "fail" if low.any() else "pass", f"dp > {res / 1e3:g} kPa")

    # missing inputs
    if "permeability" in ds:
        miss = ~np.isfinite(ds["permeability"].values) & ~(flags & FLAGS["dp_at_or_below_resolution"]).astype(bool)
        flags[miss] |= FLAGS["missing_input"]
        if miss.any():
            findings.append(_finding("missing_values", "info", None,
                                     f"{int(miss.sum())} record(s) lack an input of the permeability",
                                     records=int(miss.sum()), first_line=_first_line(ds, miss)))

    # logged flow area vs width x flow width
    if "flow_area" in ds and "pack_width" in ds:
        expect = ds["pack_width"].values * config.si("cell", "flow_width")
        ratio = ds["flow_area"].values / expect
        med = float(np.nanmedian(ratio)) if np.isfinite(ratio).any() else np.nan
        tol_a = config.get("qc", "flow_area_tolerance_percent") / 100
        status = "pass" if abs(med - 1) <= tol_a else "fail"
        if status == "fail":
            findings.append(_finding("flow_area", "warning", None,
                                     f"the logged flow area is {100 * (med - 1):+.2f} % from width x flow width "
                                     f"({config.si('cell', 'flow_width') * 1e3:.2f} mm): check cell.flow_width",
                                     value=med))
        check("flow_area", status, f"logged area within {tol_a * 100:g} % of width x flow width")

    # lab's own permeability vs ours
    if "permeability_lab" in ds and "permeability" in ds:
        ratio = ds["permeability"].values / ds["permeability_lab"].values
        ratio = ratio[np.isfinite(ratio)]
        if ratio.size:
            findings.append(_finding("lab_permeability", "info", None,
                                     f"labkit / lab permeability: median {np.median(ratio):.4f}, range "
                                     f"{ratio.min():.4f}-{ratio.max():.4f} over {ratio.size} records",
                                     value=float(np.median(ratio))))

    # time gaps
    if n > 2:
        dt = np.diff(t)
        med = np.median(dt)
        gaps = dt > 10 * med if med > 0 else np.zeros_like(dt, bool)
        if gaps.any():
            findings.append(_finding("time_gaps", "info", None,
                                     f"{int(gaps.sum())} gap(s) longer than 10x the median interval "
                                     f"{med:.1f} s (longest {dt.max() / 60:.1f} min)", records=int(gaps.sum()),
                                     first_line=_first_line(ds, np.concatenate([[False], gaps]))))

    # multi-rate fit quality
    if len(stages) and "multirate_r2" in stages:
        for _, row in stages.iterrows():
            if row["multirate_n_rates"] >= 2 and np.isfinite(row["multirate_r2"]):
                if row["multirate_r2"] < 0.98 or abs(row["multirate_intercept_fraction"]) > 0.1:
                    findings.append(_finding("multirate", "warning", int(row["stage"]),
                                             f"hold {int(row['stage'])}: multi-rate fit R2 {row['multirate_r2']:.4f}, "
                                             f"intercept {100 * row['multirate_intercept_fraction']:+.1f} % of mean dp "
                                             "(non-Darcy flow or a transducer offset?)"))
    checks.append({"check": "ramps", "status": "info", "detail": "measured loading rates", "ramps": ramp_info})
    return checks, findings, flags


# ---------------------------------------------------------------- results
@dataclass
class ReductionResult:
    records: object  # xarray.Dataset
    stages: object  # pandas.DataFrame
    qc: dict
    metadata: dict = field(default_factory=dict)


def reduce_run(ds, metadata, config, *, viscosity_method=None, salinity=None, outputs=("records", "stages", "qc")):
    """The whole chain: records -> stages -> QC, computing only what ``outputs`` need.

    ``outputs`` may name ``"records"``, ``"stages"``, ``"qc"`` or ``"stage_boundaries"``
    (the last needs only the net stress: no viscosity, no permeability).
    """
    outputs = set(outputs)
    source = metadata.get("source")
    only_boundaries = outputs <= {"stage_boundaries"}
    targets = ("closure_stress",) if only_boundaries else ("closure_stress", "conductivity")
    order = np.argsort(ds["time"].values, kind="stable")
    if np.any(np.diff(order) != 1):
        ds = ds.isel(time=order)
    ds, ctx = reduce_records(ds, config, targets, viscosity_method=viscosity_method, salinity=salinity,
                             source=source)
    segments = detect_stages(
        ds["time"].values, ds["closure_stress"].values,
        rate_window=config.si("stages", "rate_window"),
        ramp_rate_threshold=config.si("stages", "ramp_rate_threshold"),
        min_hold=config.si("stages", "min_hold"),
    )
    seg_table = [{"kind": s.kind, "start_h": s.t_start / HOUR, "end_h": s.t_end / HOUR,
                  "first_line": int(ds["source_line"].values[s.start]) if "source_line" in ds else None,
                  "last_line": int(ds["source_line"].values[s.stop - 1]) if "source_line" in ds else None}
                 for s in segments]
    if only_boundaries:
        return ReductionResult(ds, None, {"segments": seg_table}, {**metadata, "steps": ctx["steps"]})
    stages, findings = summarise_stages(ds, segments, config, ctx)
    checks, qc_findings, flags = quality_checks(ds, segments, stages, config)
    findings = findings + qc_findings
    stress_ok = np.isfinite(ds["closure_stress"].values)
    if not stress_ok.any():
        findings.insert(0, _finding("stages", "warning", None,
                                    "no net closure stress in any record (closure or pore pressure missing): "
                                    "no stage can be found"))
    elif not any(s.kind == "hold" for s in segments):
        findings.insert(0, _finding("stages", "warning", None,
                                    "no hold found: the stress never stays level for "
                                    f"{config.si('stages', 'min_hold') / 60:g} min"))
    for note in ctx["notes"]:
        findings.append(_finding("note", "info", None, note))
    ds["qc_flags"] = ("time", flags, {
        "long_name": "QC flags per record",
        "flag_masks": np.array(list(FLAGS.values()), dtype=np.int32),
        "flag_meanings": " ".join(FLAGS),
    })
    qc = {
        "standard": "API RP 19D / ISO 13503-5",
        "checks": checks,
        "findings": findings,
        "segments": seg_table,
        "viscosity_method": ctx.get("viscosity_method_used"),
        "counts": {sev: sum(1 for f in findings if f["severity"] == sev) for sev in ("error", "warning", "info")},
    }
    meta = {**metadata, "steps": ctx["steps"], "viscosity_method": ctx.get("viscosity_method_used")}
    return ReductionResult(ds if "records" in outputs or "qc" in outputs else None, stages, qc, meta)
