"""Stage summaries: one row of window statistics per hold, built by a list of column providers.

Each provider is a function ``provider(hold: HoldWindow) -> dict`` returning columns of the
hold's row (lab units, names from :data:`labkit.constants.LAB_COLUMNS` where the table has
them); it may append findings to ``hold.findings``. :func:`summarise_stages` calls the
providers of :data:`STAGE_COLUMN_PROVIDERS` in order, so a later provider sees the columns of
the earlier ones in ``hold.row``. A new per-stage quantity (an uncertainty, a trend) is one
function added with :func:`register_stage_columns`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable

import numpy as np

from labkit.constants import DARCY, HOUR, LAB_COLUMNS, PSI, LabColumn
from labkit.reduction.levels import base_level_records, flow_level_labels
from labkit.reduction.multirate import multirate_fit
from labkit.reduction.qc.base import finding
from labkit.reduction.stages import Segment
from labkit.uncertainty.stage import record_selector

__all__ = ["HoldWindow", "STAGE_COLUMN_PROVIDERS", "register_stage_columns", "summarise_stages", "test_stages",
           "STAGE_VARIABLES", "window_bounds", "all_finite"]

#: Per-record variables a summary may use (those present are handed to the providers).
STAGE_VARIABLES = ("closure_stress", "temperature", "viscosity", "pack_width", "width_1", "width_2",
                   "pore_pressure", "flow_rate", "differential_pressure", "permeability", "conductivity",
                   "permeability_lab", "pore_pressure_abs")

#: The leading columns of stages.csv, in this order (a contract); the rest follow as provided.
LEADING_COLUMNS = ["stage", "kind", "closure_stress_psi", "hold_hours", "temperature_C", "viscosity_cP",
                   "width_mm", "permeability_D", "conductivity_mDft", "n_records"]


@dataclass
class HoldWindow:
    """One hold and its averaging window, as handed to every stage-column provider.

    ``var`` maps variable names to the whole-run SI arrays (time-sorted); ``window`` is the
    slice of the averaging window; ``row`` holds the columns computed so far.
    """

    stage: int
    segment: Segment
    window: slice
    time: np.ndarray
    var: dict
    config: object  # labkit.config.RunConfig
    row: dict = field(default_factory=dict)
    findings: list = field(default_factory=list)
    ctx: dict = field(default_factory=dict)  # the reduction context (viscosity method used, qc_sections)
    cache: dict = field(default_factory=dict)  # what several providers of this hold use, computed once
    deferred: list = field(default_factory=list)  # see defer()

    def values(self, name):
        """The window records of variable ``name`` (SI), or None when the run lacks it."""
        return self.var[name][self.window] if name in self.var else None

    def defer(self, action: Callable[[], None]):
        """Run ``action`` (a change to state shared by the holds, e.g. an entry of a qc.json section)
        once every hold is summarised, in hold order: holds may be summarised at once, through the
        executor handed to :func:`summarise_stages`."""
        self.deferred.append(action)

    def flow_levels(self, gap_percent, min_records):
        """The flow level of every window record, ``(labels, n_levels)``
        (:func:`.levels.flow_level_labels` of the window's flow rate), found once a hold for the
        multi-rate fit, the Forchheimer levels and the base-rate trend; None without a flow rate."""
        key = ("flow_levels", gap_percent, min_records)
        if key not in self.cache:
            q = self.values("flow_rate")
            self.cache[key] = None if q is None else flow_level_labels(q, gap_percent=gap_percent,
                                                                       min_records=min_records)
        return self.cache[key]

    def base_rate(self):
        """Indices within the window of the records at the base flow rate
        (:func:`.levels.base_level_records` of :meth:`flow_levels` with the ``[multirate]`` settings,
        counting the records with a finite permeability):
        the records a multi-rate hold's permeability and conductivity come from; None for a hold
        with fewer than two flow levels (every window record counts)."""
        key = ("base_rate",)
        if key not in self.cache:
            levels = self.flow_levels(self.config.get("multirate", "rate_gap_percent"),
                                      self.config.get("multirate", "min_records_per_rate"))
            k = self.values("permeability")
            self.cache[key] = None if levels is None else base_level_records(
                *levels, valid=None if k is None else np.isfinite(k))
        return self.cache[key]

    def stage_values(self, name):
        """The window records a stage quantity of the flow (``permeability``, ``conductivity``,
        ``permeability_lab``) is averaged over: those at the base rate (:meth:`base_rate`)."""
        x = self.values(name)
        base = self.base_rate()
        if x is None or base is None:
            return x
        if ("base_rate_selector",) not in self.cache:
            self.cache[("base_rate_selector",)] = record_selector(base)
        return x[self.cache[("base_rate_selector",)]]


def all_finite(x) -> bool:
    """True when every value of ``x`` is finite, in one pass: a NaN or an infinity makes the sum
    NaN or infinite (and so may an overflow of large finite values: then False, to be safe)."""
    if x.size == 0:
        return False
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(np.add.reduce(x)))


def _mean_std(x, total):
    """Mean and sample std of the finite float64 array ``x`` whose sum is ``total``: the operations of
    ``x.mean()`` and ``x.std(ddof=1)`` (the same values to the last bit), with the sum taken once."""
    m = total / x.size
    if x.size < 2:
        return float(m), 0.0
    d = x - m
    np.multiply(d, d, out=d)
    return float(m), float(np.sqrt(np.add.reduce(d) / (x.size - 1)))


def _nan_stats(x):
    """Mean, sample std and count of the finite values; never inf (values near the float limit
    are scaled first, so the sums cannot overflow)."""
    if x.dtype == np.float64 and x.ndim == 1 and x.size:  # the usual window: no copy of its finite values
        with np.errstate(over="ignore", invalid="ignore"):
            total = np.add.reduce(x)  # NaN or infinite unless every value is finite (as all_finite)
            if np.isfinite(total):
                m, s = _mean_std(x, total)
                if np.isfinite(m) and np.isfinite(s):
                    return m, s, int(x.size)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return np.nan, np.nan, 0
    with np.errstate(over="ignore", invalid="ignore"):
        m, s = float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else 0.0
        if not (np.isfinite(m) and np.isfinite(s)):
            scale = float(np.abs(x).max())
            y = x / scale
            m, s = float(y.mean()) * scale, float(y.std(ddof=1)) * scale if x.size > 1 else 0.0
    return (m if np.isfinite(m) else np.nan), (s if np.isfinite(s) else np.nan), int(x.size)


def window_bounds(seg: Segment, t, cfg):
    """Index bounds ``(a, b)`` of the averaging window of a hold: skip_start, then window_length."""
    skip = cfg.si("averaging", "skip_start")
    length = cfg.si("averaging", "window_length")
    w0 = seg.t_start + skip
    w1 = seg.t_end if length is None else min(seg.t_end, w0 + length)
    a = seg.start + int(np.searchsorted(t[seg.start:seg.stop], w0, side="left"))
    b = seg.start + int(np.searchsorted(t[seg.start:seg.stop], w1, side="right"))
    return a, b


def _hold_columns(hold: HoldWindow) -> dict:
    seg, t, sl = hold.segment, hold.time, hold.window
    mean, std, _ = _nan_stats(hold.values("closure_stress"))
    stress = LAB_COLUMNS["closure_stress"]
    return {
        "stage": hold.stage,
        "kind": "conditioning" if mean < hold.config.si("stages", "conditioning_below") else "test",
        stress.column: stress.from_si(mean),
        f"{stress.column}_std": std / stress.factor,
        "start_h": seg.t_start / HOUR,
        "end_h": seg.t_end / HOUR,
        "hold_hours": (seg.t_end - seg.t_start) / HOUR,
        "window_start_h": t[sl.start] / HOUR,
        "window_end_h": t[sl.stop - 1] / HOUR,
    }


#: variable -> the lab column of its window mean (and ``<column>_std``), in stages.csv order.
WINDOW_MEANS = (
    ("temperature", LAB_COLUMNS["temperature"]),
    ("pore_pressure", LabColumn("pore_pressure", "pore_pressure_psi", "psi", PSI, "Pore pressure")),
    ("viscosity", LAB_COLUMNS["viscosity"]),
    ("pack_width", LAB_COLUMNS["width"]),
    ("width_1", LabColumn("width_1", "width_1_mm", "mm", 1e-3, "Pack width, sensor 1")),
    ("width_2", LabColumn("width_2", "width_2_mm", "mm", 1e-3, "Pack width, sensor 2")),
    ("flow_rate", LAB_COLUMNS["flow_rate"]),
    ("differential_pressure", LAB_COLUMNS["differential_pressure"]),
    ("permeability", LAB_COLUMNS["permeability"]),
    ("conductivity", LAB_COLUMNS["conductivity"]),
)
#: the window means taken over the base-rate records of a multi-rate hold (:meth:`HoldWindow.stage_values`)
BASE_RATE_MEANS = ("permeability", "conductivity", "permeability_lab")
_LAB_PERMEABILITY = LabColumn("permeability_lab", "permeability_lab_D", "D", DARCY, "Lab's permeability", True)


def _window_means(hold: HoldWindow) -> dict:
    out = {}
    means = WINDOW_MEANS + (((_LAB_PERMEABILITY.quantity, _LAB_PERMEABILITY),) if "permeability_lab" in hold.var
                            else ())
    for name, col in means:
        x = hold.stage_values(name) if name in BASE_RATE_MEANS else hold.values(name)
        if x is None:
            out[col.column], out[f"{col.column}_std"] = np.nan, np.nan
            continue
        m, s, _ = _nan_stats(x)
        out[col.column] = col.from_si(m)
        out[f"{col.column}_std"] = s / col.factor
    k = hold.values("permeability")
    out["n_records"] = int(hold.window.stop - hold.window.start)
    out["n_valid"] = int(np.count_nonzero(np.isfinite(k))) if k is not None else 0
    return out


def _multirate_columns(hold: HoldWindow) -> dict:
    cfg = hold.config
    q, dp = hold.values("flow_rate"), hold.values("differential_pressure")
    fit = None
    if q is not None and dp is not None:
        fit = multirate_fit(q, dp, gap_percent=cfg.get("multirate", "rate_gap_percent"),
                            min_records_per_rate=cfg.get("multirate", "min_records_per_rate"),
                            window=hold)
    if fit is not None and fit["slope"] > 0 and "viscosity" in hold.var:
        mu = np.nanmean(hold.values("viscosity"))
        w = np.nanmean(hold.values("pack_width"))
        k_fit = mu * cfg.si("cell", "port_spacing") / (w * cfg.si("cell", "flow_width") * fit["slope"])
        return dict(multirate_n_rates=fit["n_rates"],
                    multirate_permeability_D=LAB_COLUMNS["permeability"].from_si(k_fit),
                    multirate_conductivity_mDft=LAB_COLUMNS["conductivity"].from_si(k_fit * w),
                    multirate_r2=fit["r2"], multirate_intercept_fraction=fit["intercept"] / fit["mean_dp"])
    return dict(multirate_n_rates=0 if fit is None else fit["n_rates"], multirate_permeability_D=np.nan,
                multirate_conductivity_mDft=np.nan, multirate_r2=np.nan, multirate_intercept_fraction=np.nan)


#: The providers of the stage table, called in order for every hold.
STAGE_COLUMN_PROVIDERS: list[Callable[[HoldWindow], dict]] = [_hold_columns, _window_means, _multirate_columns]


def register_stage_columns(provider: Callable[[HoldWindow], dict]):
    """Add a provider of stage columns (usable as a decorator); it runs after the built-in ones."""
    if provider not in STAGE_COLUMN_PROVIDERS:
        STAGE_COLUMN_PROVIDERS.append(provider)
    return provider


def _summarise_all(holds, providers, executor=None):
    """Every provider on every hold: the first hold alone first (providers set up what they share),
    then the others one after another, or through ``executor`` (a
    :class:`concurrent.futures.Executor`) when given.  Each hold's row is the same either way."""
    def one(hold):
        for provider in providers:
            hold.row.update(provider(hold))

    if not holds:
        return
    one(holds[0])
    if executor is None:
        for hold in holds[1:]:
            one(hold)
        return
    for _ in executor.map(one, holds[1:]):  # the first error is raised here
        pass


def _hold_window(n, seg, t, var, config, findings, ctx=None):
    a, b = window_bounds(seg, t, config)
    if b - a < config.get("averaging", "min_records"):
        a, b = seg.start + (seg.stop - seg.start) // 2, seg.stop
        findings.append(finding("averaging_window", "info", n,
                                f"hold {n} is too short for the configured window; its second half "
                                f"({b - a} records) is averaged instead"))
    return HoldWindow(stage=n, segment=seg, window=slice(a, b), time=t, var=var, config=config,
                      ctx=ctx if ctx is not None else {})


def summarise_stages(ds, segments, config, ctx=None, providers=None, executor=None):
    """One row per hold: window statistics in lab units and the multi-rate fit.

    ``providers`` defaults to :data:`STAGE_COLUMN_PROVIDERS`.  ``executor`` (a
    :class:`concurrent.futures.Executor` running its calls in this process, as a thread pool does:
    the holds' rows are filled in place; numpy releases the GIL in the window statistics)
    summarises the holds after the first; None (the default) runs them one after another.  Rows, findings and deferred actions (:meth:`HoldWindow.defer`) come in hold order
    either way, so the table is the same.
    Returns ``(pandas.DataFrame, list_of_findings)``.
    """
    import pandas as pd

    t = ds["time"].values
    findings: list = []
    var = {k: ds[k].values for k in STAGE_VARIABLES if k in ds}
    holds, before = [], []
    for n, seg in enumerate((s for s in segments if s.kind == "hold"), start=1):
        before.append([])  # the window's own findings come before the providers' for each hold
        holds.append(_hold_window(n, seg, t, var, config, before[-1], ctx))
    _summarise_all(holds, list(providers or STAGE_COLUMN_PROVIDERS), executor)
    rows = []
    for hold, window_findings in zip(holds, before):
        for action in hold.deferred:
            action()
        findings.extend(window_findings + hold.findings)
        rows.append(hold.row)
    frame = pd.DataFrame(rows)
    if frame.empty:
        return pd.DataFrame(columns=LEADING_COLUMNS), findings
    rest = [c for c in frame.columns if c not in LEADING_COLUMNS]
    frame = frame[LEADING_COLUMNS + rest]
    numeric = frame.select_dtypes("number").columns
    if len(numeric) and np.isinf(frame[numeric].to_numpy(dtype=float)).any():  # an overflow: missing
        frame[numeric] = frame[numeric].replace([np.inf, -np.inf], np.nan)
    return frame, findings


def test_stages(stages):
    """The test stages of a stage table (all stages where it marks none), by closure stress."""
    if "kind" in stages.columns and (stages["kind"] == "test").any():
        stages = stages[stages["kind"] == "test"]
    return stages.sort_values("closure_stress_psi")
