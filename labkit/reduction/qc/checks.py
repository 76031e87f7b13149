"""The built-in QC checks against API RP 19D / ISO 13503-5, one function each.

Registered in the order they run and appear in qc.json. Every threshold is a key of the run
configuration (``[qc]`` unless stated), with its default and unit in the schema.
"""
from __future__ import annotations

import numpy as np

from labkit.constants import HOUR, PSI, ZERO_CELSIUS
from labkit.reduction.levels import line_fit
from labkit.reduction.physics import FLAGS, above_resolution
from labkit.reduction.qc.base import CheckResult, QCContext, finding, first_line, register_check
from labkit.units import plural

__all__ = ["measure_ramps"]


def _le(value, limit):
    return "<=" if value <= limit else ">"


def measure_ramps(ds, segments, config):
    """Loading rate of each ramp between two holds (least squares; the ends of width
    ``stages.rate_window`` left out). A list of ``{from_h, to_h, rate_psi_min, first_line,
    last_line, index}``; the ramps before the first and after the last hold are partial: left out."""
    t, stress = ds["time"].values, ds["closure_stress"].values
    window = config.si("stages", "rate_window")
    out = []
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
        rate = line_fit(x[ok], y[ok]).slope
        line = "source_line" in ds
        out.append({"from_h": seg.t_start / HOUR, "to_h": seg.t_end / HOUR, "rate_psi_min": rate * 60 / PSI,
                    "first_line": int(ds["source_line"].values[seg.start]) if line else None,
                    "last_line": int(ds["source_line"].values[seg.stop - 1]) if line else None})
    return out


@register_check("ramp_rate", needs=("closure_stress",))
def _ramp_rate(ctx: QCContext) -> CheckResult:
    nominal = ctx.qc("ramp_rate") * 60 / PSI
    tol = ctx.qc("ramp_rate_tolerance_percent")
    ramps = measure_ramps(ctx.ds, ctx.segments, ctx.config)
    if not ramps:
        return CheckResult("skipped", "no complete ramp between two holds")
    findings = []
    for r in ramps:
        rate = abs(r["rate_psi_min"])
        if abs(rate - nominal) > tol / 100.0 * nominal:
            findings.append(finding("ramp_rate", "warning", None,
                                    f"ramp at {r['from_h']:.2f}-{r['to_h']:.2f} h runs at {rate:.1f} psi/min; "
                                    f"expected {nominal:g} psi/min +/- {tol:g} %", value=rate,
                                    first_line=r["first_line"]))
    rates = [abs(r["rate_psi_min"]) for r in ramps]
    worst = max(rates, key=lambda v: abs(v - nominal))
    dev = 100.0 * abs(worst - nominal) / nominal
    return CheckResult("fail" if findings else "pass",
                       f"{plural(len(ramps), 'ramp')} between holds at {min(rates):.1f}-{max(rates):.1f} psi/min; worst "
                       f"{worst:.1f} psi/min, {dev:.1f} % {_le(dev, tol)} {tol:g} % of {nominal:g} psi/min",
                       findings, value=worst)


@register_check("hold_duration", stage_table=True)
def _hold_duration(ctx: QCContext) -> CheckResult:
    nominal, tol = ctx.qc("hold_duration"), ctx.qc("hold_duration_tolerance")
    stages = ctx.stages
    test = stages[stages["kind"] == "test"] if len(stages) else stages
    if len(test) == 0:
        return CheckResult("skipped", "no test hold (every hold is below stages.conditioning_below)")
    findings = []
    for _, row in test.iterrows():
        if abs(row["hold_hours"] * HOUR - nominal) > tol:
            findings.append(finding("hold_duration", "warning", int(row["stage"]),
                                    f"hold {int(row['stage'])} at {row['closure_stress_psi']:.0f} psi lasts "
                                    f"{row['hold_hours']:.2f} h; expected {nominal / HOUR:g} +/- "
                                    f"{tol / HOUR:g} h", value=float(row["hold_hours"])))
    hours = test["hold_hours"].to_numpy(dtype=float)
    worst = float(hours[np.argmax(np.abs(hours * HOUR - nominal))])
    off = abs(worst * HOUR - nominal) / HOUR
    return CheckResult("fail" if findings else "pass",
                       f"{plural(len(test), 'test hold')} of {hours.min():.2f}-{hours.max():.2f} h; worst |{worst:.2f} h - "
                       f"{nominal / HOUR:g} h| = {off:.2f} h {_le(off, tol / HOUR)} {tol / HOUR:g} h", findings,
                       value=worst)


@register_check("temperature", needs=("temperature",), flag="temperature_off_hold_median",
                skip_reason="no temperature channel")
def _temperature(ctx: QCContext) -> CheckResult:
    T, ds = ctx.ds["temperature"].values, ctx.ds
    ttol = ctx.qc("temperature_tolerance")
    mask = np.zeros(T.size, dtype=bool)
    findings, worst_all = [], np.nan
    for k, seg in enumerate(ctx.holds, start=1):
        seg_t = T[seg.start:seg.stop]
        med = np.nanmedian(seg_t) if np.isfinite(seg_t).any() else np.nan
        dev = np.abs(seg_t - med)
        off = dev > ttol
        if np.isfinite(dev).any():
            worst_all = np.fmax(worst_all, np.nanmax(dev))
        if off.any():
            mask[seg.start:seg.stop] = off
            findings.append(finding("temperature", "warning", k,
                                    f"hold {k}: {plural(off.sum(), 'record')} more than {ttol:g} K from the "
                                    f"hold median {med - ZERO_CELSIUS:.2f} degC (worst {np.nanmax(dev):.2f} K)",
                                    records=int(off.sum()), first_line=first_line(ds, off, seg.start)))
    if not np.isfinite(worst_all):
        return CheckResult("skipped", "no hold with a temperature reading")
    return CheckResult("fail" if findings else "pass",
                       f"max |T - hold median| = {worst_all:.2f} K {_le(worst_all, ttol)} {ttol:g} K", findings,
                       mask, value=float(worst_all))


@register_check("pore_pressure", needs=("pore_pressure",), flag="pore_pressure_out_of_range",
                skip_reason="no pore pressure channel")
def _pore_pressure(ctx: QCContext) -> CheckResult:
    ds = ctx.ds
    pp = ds["pore_pressure"].values
    if ds["pore_pressure"].attrs.get("pressure_reference") == "absolute":
        pp = pp - ctx.config.si("fluid", "atmospheric_pressure")
    lo, hi = ctx.qc("pore_pressure_min"), ctx.qc("pore_pressure_max")
    if not np.isfinite(pp).any():
        return CheckResult("skipped", "no pore pressure reading")
    out = np.isfinite(pp) & ((pp < lo) | (pp > hi))
    pmin, pmax = np.nanmin(pp) / PSI, np.nanmax(pp) / PSI
    findings = []
    if out.any():
        findings.append(finding("pore_pressure", "warning", None,
                                f"{plural(out.sum(), 'record')} with back pressure outside {lo / PSI:g}-{hi / PSI:g} "
                                f"psi gauge (range {pmin:.0f}-{pmax:.0f} psi)", records=int(out.sum()),
                                first_line=first_line(ds, out)))
    where = "outside" if out.any() else "within"
    return CheckResult("fail" if out.any() else "pass",
                       f"back pressure {pmin:.1f}-{pmax:.1f} psi gauge, {where} {lo / PSI:g}-{hi / PSI:g} psi",
                       findings, out)


@register_check("width_sensors", needs=("width_1", "width_2"), flag="width_sensors_disagree",
                skip_reason="fewer than two width sensors")
def _width_sensors(ctx: QCContext) -> CheckResult:
    ds = ctx.ds
    wtol = ctx.config.si("width_sensors", "disagreement_tolerance")
    diff = np.abs(ds["width_1"].values - ds["width_2"].values)
    if not np.isfinite(diff).any():
        return CheckResult("skipped", "no record with both width sensors")
    off = np.isfinite(diff) & (diff > wtol)
    worst = float(np.nanmax(diff))
    findings = []
    if off.any():
        findings.append(finding("width_sensors", "warning", None,
                                f"{plural(off.sum(), 'record')} where the width sensors differ by more than "
                                f"{wtol * 1e3:g} mm (worst {worst * 1e3:.3f} mm)", records=int(off.sum()),
                                first_line=first_line(ds, off)))
    return CheckResult("fail" if off.any() else "pass",
                       f"max |w1 - w2| = {worst * 1e3:.3f} mm {_le(worst, wtol)} {wtol * 1e3:g} mm "
                       "(width_sensors.disagreement_tolerance)", findings, off, value=worst * 1e3)


@register_check("differential_pressure", needs=("differential_pressure",), flag="dp_at_or_below_resolution")
def _differential_pressure(ctx: QCContext) -> CheckResult:
    ds = ctx.ds
    res = ctx.qc("differential_pressure_resolution")
    dp = ds["differential_pressure"].values
    if not np.isfinite(dp).any():
        return CheckResult("skipped", "no differential pressure reading")
    low = np.isfinite(dp) & ~above_resolution(dp, res)
    dmin = float(np.nanmin(dp))
    findings = []
    if low.any():
        findings.append(finding("differential_pressure", "warning", None,
                                f"{plural(low.sum(), 'record')} with dp at or below the resolution "
                                f"{res / 1e3:g} kPa: their permeability is missing", records=int(low.sum()),
                                first_line=first_line(ds, low)))
    return CheckResult("fail" if low.any() else "pass",
                       f"min dp = {dmin / 1e3:.4g} kPa {'<=' if low.any() else '>'} {res / 1e3:g} kPa "
                       f"({plural(low.sum(), 'record')} at or below)", findings, low, value=dmin / 1e3)


@register_check("flow_rate", needs=("flow_rate",), flag="flow_at_or_below_resolution")
def _flow_rate(ctx: QCContext) -> CheckResult:
    ds = ctx.ds
    res = ctx.qc("flow_rate_resolution")
    q = ds["flow_rate"].values
    if not np.isfinite(q).any():
        return CheckResult("skipped", "no flow rate reading")
    low = np.isfinite(q) & ~above_resolution(q, res)
    qmin, to_ml = float(np.nanmin(q)), 60e6  # m^3/s -> ml/min
    findings = []
    if low.any():
        neg = int(np.count_nonzero(q[low] < 0))
        findings.append(finding("flow_rate", "warning", None,
                                f"{plural(low.sum(), 'record')} with a flow at or below the resolution "
                                f"{res * to_ml:g} ml/min ({neg} negative): their permeability is missing",
                                records=int(low.sum()), first_line=first_line(ds, low)))
    return CheckResult("fail" if low.any() else "pass",
                       f"min Q = {qmin * to_ml:.4g} ml/min {'<=' if low.any() else '>'} {res * to_ml:g} ml/min "
                       f"({plural(low.sum(), 'record')} at or below)", findings, low, value=qmin * to_ml)


@register_check("net_stress", needs=("closure_stress",), flag="net_stress_negative")
def _net_stress(ctx: QCContext) -> CheckResult:
    ds = ctx.ds
    tol = ctx.qc("net_stress_tolerance")
    sigma = ds["closure_stress"].values
    if not np.isfinite(sigma).any():
        return CheckResult("skipped", "no net closure stress in any record")
    with np.errstate(invalid="ignore"):
        neg = np.isfinite(sigma) & (sigma < -tol)
    smin = float(np.nanmin(sigma)) / PSI
    findings = []
    if neg.any():
        findings.append(finding("net_stress", "warning", None,
                                f"{plural(neg.sum(), 'record')} with the closure pressure below the pore pressure "
                                f"(net stress down to {smin:.0f} psi): physically impossible in a loaded cell; "
                                "check the pressure columns, their units and the decimal mark",
                                records=int(neg.sum()), first_line=first_line(ds, neg)))
    return CheckResult("fail" if neg.any() else "pass",
                       f"min net stress = {smin:.1f} psi {'<' if neg.any() else '>='} -{tol / PSI:g} psi",
                       findings, neg, value=smin)


@register_check("missing_values", needs=("permeability",), flag="missing_input")
def _missing_values(ctx: QCContext) -> CheckResult:
    # records whose permeability another check already explains (dp or flow at resolution) are not counted
    ds = ctx.ds
    explained = (ctx.flags & (FLAGS["dp_at_or_below_resolution"] | FLAGS["flow_at_or_below_resolution"])).astype(bool)
    miss = ~np.isfinite(ds["permeability"].values) & ~explained
    n, limit = miss.size, ctx.qc("missing_values_max_percent")
    share = 100.0 * miss.sum() / n if n else 0.0
    findings = []
    if miss.any():
        findings.append(finding("missing_values", "info", None,
                                f"{plural(miss.sum(), 'record')} without an input of the permeability",
                                records=int(miss.sum()), first_line=first_line(ds, miss)))
    return CheckResult("fail" if share > limit else "pass",
                       f"{int(miss.sum()):,} of {plural(n, 'record')} without an input of the permeability: {share:.3g} % "
                       f"{_le(share, limit)} {limit:g} %", findings, miss, value=share)


@register_check("flow_area", needs=("flow_area", "pack_width"), skip_reason="no logged flow area")
def _flow_area(ctx: QCContext) -> CheckResult:
    flow_width = ctx.config.si("cell", "flow_width")
    ratio = ctx.ds["flow_area"].values / (ctx.ds["pack_width"].values * flow_width)
    if not np.isfinite(ratio).any():
        return CheckResult("skipped", "no record with both a logged flow area and a pack width")
    med = float(np.nanmedian(ratio))
    tol = ctx.qc("flow_area_tolerance_percent")
    dev = 100.0 * abs(med - 1)
    findings = []
    if dev > tol:
        findings.append(finding("flow_area", "warning", None,
                                f"the logged flow area is {100 * (med - 1):+.2f} % from width x flow width "
                                f"({flow_width * 1e3:.2f} mm): check cell.flow_width", value=med))
    return CheckResult("fail" if dev > tol else "pass",
                       f"median logged area / (width x flow width) = {med:.4f}: {dev:.2f} % {_le(dev, tol)} "
                       f"{tol:g} %", findings, value=med)


@register_check("lab_permeability", needs=("permeability", "permeability_lab"),
                skip_reason="no permeability column of the lab's own")
def _lab_permeability(ctx: QCContext) -> CheckResult:
    ratio = ctx.ds["permeability"].values / ctx.ds["permeability_lab"].values
    ratio = ratio[np.isfinite(ratio)]
    if not ratio.size:
        return CheckResult("skipped", "no record with both permeabilities")
    med = float(np.median(ratio))
    tol = ctx.qc("lab_permeability_tolerance_percent")
    dev = 100.0 * abs(med - 1)
    findings = [finding("lab_permeability", "info", None,
                        f"labkit / lab permeability: median {med:.4f}, range {ratio.min():.4f}-{ratio.max():.4f} "
                        f"over {plural(ratio.size, 'record')}", value=med)]
    return CheckResult("fail" if dev > tol else "pass",
                       f"median labkit / lab permeability = {med:.4f}: {dev:.2f} % {_le(dev, tol)} {tol:g} %",
                       findings, value=med)


@register_check("time_gaps")
def _time_gaps(ctx: QCContext) -> CheckResult:
    t = ctx.time
    if t.size <= 2:
        return CheckResult("skipped", f"{plural(t.size, 'record')}: no interval to compare")
    dt = np.diff(t)
    med = float(np.median(dt))
    factor = ctx.qc("time_gap_factor")
    if not med > 0:
        return CheckResult("skipped", "the median interval between records is 0 s")
    gaps = dt > factor * med
    longest = float(dt.max())
    findings = []
    if gaps.any():
        findings.append(finding("time_gaps", "info", None,
                                f"{plural(gaps.sum(), 'gap')} longer than {factor:g}x the median interval "
                                f"{med:.1f} s (longest {longest / 60:.1f} min)", records=int(gaps.sum()),
                                first_line=first_line(ctx.ds, np.concatenate([[False], gaps]))))
    return CheckResult("fail" if gaps.any() else "pass",
                       f"longest interval {longest:.1f} s = {longest / med:.1f}x the median {med:.1f} s "
                       f"{_le(longest, factor * med)} {factor:g}x", findings, value=longest)


@register_check("multirate", stage_table=True)
def _multirate(ctx: QCContext) -> CheckResult:
    stages = ctx.stages
    r2_min, icpt_max = ctx.qc("multirate_min_r2"), ctx.qc("multirate_max_intercept_percent")
    if not len(stages) or "multirate_r2" not in stages:
        return CheckResult("skipped", "no hold")
    fits = stages[(stages["multirate_n_rates"] >= 2) & np.isfinite(stages["multirate_r2"])]
    if not len(fits):
        return CheckResult("skipped", "no hold with two or more flow rates")
    findings = []
    for _, row in fits.iterrows():
        if row["multirate_r2"] < r2_min or abs(row["multirate_intercept_fraction"]) > icpt_max / 100:
            findings.append(finding("multirate", "warning", int(row["stage"]),
                                    f"hold {int(row['stage'])}: multi-rate fit R2 {row['multirate_r2']:.4f}, "
                                    f"intercept {100 * row['multirate_intercept_fraction']:+.1f} % of mean dp "
                                    "(non-Darcy flow or a transducer offset?)"))
    r2 = float(fits["multirate_r2"].min())
    icpt = float(fits["multirate_intercept_fraction"].abs().max()) * 100
    return CheckResult("fail" if findings else "pass",
                       f"{plural(len(fits), 'fit')}: min R2 = {r2:.4f} {'>=' if r2 >= r2_min else '<'} {r2_min:g}, "
                       f"max |intercept| = {icpt:.1f} % {_le(icpt, icpt_max)} {icpt_max:g} % of mean dp",
                       findings, value=r2)
