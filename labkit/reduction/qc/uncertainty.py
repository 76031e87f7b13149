"""QC checks built on the stage uncertainty columns: ``non_darcy`` (Forchheimer number, Zeng & Grigg 2006) and
``hold_stabilisation`` (conductivity trend over the end of each test hold). Thresholds: run
configuration section ``[uncertainty]`` (``forchheimer_number_limit``, ``stabilisation_limit_percent_per_h``,
``stabilisation_window``)."""
from __future__ import annotations

import numpy as np

from labkit.reduction.qc.base import CheckResult, QCContext, finding, register_check
from labkit.units import plural

__all__ = []


def _result(entry, findings, value=None) -> CheckResult:
    return CheckResult(entry["status"], entry["detail"], findings, value=value)


@register_check("non_darcy", needs=("flow_rate", "differential_pressure", "permeability"), stage_table=True)
def _non_darcy(ctx: QCContext) -> CheckResult:
    from labkit.reduction.uncertainty_columns import non_darcy_check, thresholds

    limits = thresholds(ctx.config)
    st = ctx.stages
    if st is None or not len(st) or "forchheimer_number" not in st:
        return CheckResult("skipped", "no stage with a Forchheimer fit")
    per_stage, findings = [], []
    for _, row in st.iterrows():
        fo, n = float(row["forchheimer_number"]), int(row.get("multirate_n_rates", 0) or 0)
        if not np.isfinite(fo):
            per_stage.append({"stage": int(row["stage"]), "status": "skipped",
                              "reason": f"{plural(n, 'flow level')}; beta needs at least 3"})
            continue
        fail = fo > limits["fo_limit"]
        per_stage.append({"stage": int(row["stage"]), "status": "fail" if fail else "pass", "fo_max": fo})
        if fail:
            findings.append(finding("non_darcy", "warning", int(row["stage"]),
                                    f"hold {int(row['stage'])}: Forchheimer number {fo:.3g} at the highest rate > "
                                    f"{limits['fo_limit']:g}: {100 * fo / (1 + fo):.0f} % of dp is inertial; the "
                                    f"Darcy permeability is the intercept's {row['darcy_permeability_D']:.1f} D",
                                    value=fo))
    entry = non_darcy_check(per_stage, limits)
    done = [s["fo_max"] for s in per_stage if "fo_max" in s]
    return _result(entry, findings, max(done) if done else None)


@register_check("hold_stabilisation", needs=("conductivity",), stage_table=True)
def _hold_stabilisation(ctx: QCContext) -> CheckResult:
    """From the stage columns the uncertainty provider wrote (the trend over the last window of each hold)."""
    from labkit.reduction.uncertainty_columns import stabilisation_check, thresholds

    limits = thresholds(ctx.config)
    st = ctx.stages
    if st is None or not len(st) or "stabilisation_status" not in st:
        return CheckResult("skipped", "no stage with a conductivity trend")
    per_stage, findings = [], []
    window = limits["stabilisation_window_h"]
    for _, row in st.iterrows():
        stage, status = int(row["stage"]), str(row["stabilisation_status"])
        trend = float(row["conductivity_trend_last_percent_per_h"])
        u = float(row["conductivity_trend_last_percent_per_h_u"])
        if status not in ("pass", "fail"):
            have = (row["end_h"] - row["window_start_h"])
            reason = "conditioning stage" if row["kind"] != "test" else (
                f"averaging window {have:.2f} h is shorter than the {window:g} h the check needs" if have < window
                else "too few conductivity records at the base rate")
            per_stage.append({"stage": stage, "status": "skipped", "detail": reason})
            continue
        per_stage.append({"stage": stage, "status": status, "trend_percent_per_h": trend})
        if status == "fail":
            findings.append(finding("hold_stabilisation", "warning", stage,
                                    f"hold {stage} has not stabilised: conductivity {trend:+.3f} +/- {u:.3f} %/h "
                                    f"(k = 1) over its last {window:g} h > {limits['stabilisation_limit']:g} %/h",
                                    value=trend))
    entry = stabilisation_check(per_stage, limits)
    done = [abs(s["trend_percent_per_h"]) for s in per_stage if "trend_percent_per_h" in s]
    return _result(entry, findings, max(done) if done else None)
