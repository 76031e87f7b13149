"""The whole reduction of one run: records -> stages -> QC, and its result type."""
from __future__ import annotations

from concurrent.futures import wait
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from labkit.constants import HOUR, PSI
from labkit.errors import ReductionError
from labkit.io.dataset import record_variable
import labkit.reduction.uncertainty_columns  # noqa: F401 - registers the uncertainty stage columns
from labkit.reduction.physics import FLAGS
from labkit.reduction.qc import finding, measure_ramps, run_checks
from labkit.reduction.qc.base import record_checks, stage_checks
from labkit.reduction.stages import Segment, detect_stages
from labkit.reduction.steps import keep_lab_results, reduce_records
from labkit.reduction.summary import summarise_stages

if TYPE_CHECKING:  # pragma: no cover - for the annotations only
    from concurrent.futures import Executor

    import pandas
    import xarray

__all__ = ["ReductionResult", "RecordsWriter", "reduce_run", "record_stages", "quality_checks", "QC_STANDARD"]

QC_STANDARD = "API RP 19D / ISO 13503-5"


@dataclass
class ReductionResult:
    """What :func:`reduce_run` returns (what ``process_file`` writes to the run folder).

    records
        ``xarray.Dataset`` on ``time`` (sorted): the channels and every derived per-record
        variable in SI with ``units`` attributes, and ``qc_flags`` (bits of :data:`FLAGS`);
        written as records.nc. None when only stage boundaries were asked for.
    stages
        ``pandas.DataFrame``, one row per hold (stages.csv); None for stage boundaries only.
    qc
        The content of qc.json (``schemas/qc.schema.json``): ``standard``, ``checks``,
        ``findings``, ``segments``, ``holds``, ``ramps``, ``viscosity_method``, ``counts``.
    metadata
        The ingest metadata plus ``steps`` (the planned steps) and ``viscosity_method``.
    segments
        The detected holds and ramps (:class:`Segment`, indices into ``records``).
    """

    records: xarray.Dataset | None
    stages: pandas.DataFrame | None
    qc: dict
    metadata: dict = field(default_factory=dict)
    segments: list[Segment] = field(default_factory=list)


class RecordsWriter(Protocol):
    """Where :func:`reduce_run` hands its records as they become final, e.g. records.nc written
    meanwhile (:class:`labkit.io.BackgroundNetcdf`).

    :meth:`begin` is called once, then :meth:`add` once, then, where the writer has it,
    :meth:`complete` once; each gets the records as they are then.  Each Dataset has the variables
    of the call before first, in the same order, and the new ones after them; a writer that keeps
    what an earlier call gave it must compare values (a step may replace a variable), as
    :class:`labkit.io.BackgroundNetcdf` does.  :meth:`complete` may be called from another thread
    than the others (while the holds are summarised).  Committing the file (with the attributes)
    or throwing it away is up to the caller, after :func:`reduce_run` returns or raises.
    """

    def begin(self, ds: xarray.Dataset) -> None:
        """The channels are final: sorted by time, the lab's own results renamed."""

    def add(self, ds: xarray.Dataset) -> None:
        """The derived per-record variables are final too (all but ``stage`` and ``qc_flags``)."""

    def complete(self, ds: xarray.Dataset, metadata: dict) -> None:
        """Every per-record variable is final (``stage`` and ``qc_flags`` too); ``metadata`` is the
        result's (:attr:`ReductionResult.metadata`).  Optional: a writer without it is not called."""


def quality_checks(ds, segments, stages, config):
    """QC against API RP 19D / ISO 13503-5; returns ``(checks, findings, flags)``.

    ``checks`` lists every registered check with ``status`` pass/fail/skipped and a detail
    stating the measured value and the criterion, ``findings`` the problems (never raised),
    ``flags`` the per-record bitmask. See :mod:`labkit.reduction.qc`.
    """
    return run_checks(ds, segments, stages, config)


def _segment_table(ds, segments):
    lines = ds["source_line"].values if "source_line" in ds else None
    return [{"kind": s.kind, "start_h": s.t_start / HOUR, "end_h": s.t_end / HOUR,
             "first_line": int(lines[s.start]) if lines is not None else None,
             "last_line": int(lines[s.stop - 1]) if lines is not None else None} for s in segments]


def _hold_table(seg_table, stages):
    holds = [dict(s) for s in seg_table if s["kind"] == "hold"]
    for n, h in enumerate(holds, start=1):
        del h["kind"]
        h["stage"] = n
        if stages is not None and len(stages) >= n:
            h["closure_stress_psi"] = float(stages["closure_stress_psi"].iloc[n - 1])
            h["stage_kind"] = str(stages["kind"].iloc[n - 1])
    return holds


def _stage_findings(ds, segments, config):
    if not np.isfinite(ds["closure_stress"].values).any():
        return [finding("stages", "warning", None,
                        "no net closure stress in any record (closure or pore pressure missing): "
                        "no stage can be found")]
    if not any(s.kind == "hold" for s in segments):
        return [finding("stages", "warning", None,
                        f"no hold found: the stress never stays level for {config.si('stages', 'min_hold') / 60:g} min")]
    return []


def refuse_impossible(ds, ctx, config, source=None):
    """Raise :class:`ReductionError` where the run cannot be right: the net closure stress below
    minus ``qc.net_stress_tolerance`` in every record, or no pack width above zero at all."""
    sigma = ds["closure_stress"].values
    finite = np.isfinite(sigma)
    tol = config.si("qc", "net_stress_tolerance")
    if finite.any() and np.all(sigma[finite] < -tol):
        raise ReductionError(
            f"the net closure stress is negative in all {int(finite.sum())} records "
            f"(at most {np.max(sigma[finite]) / PSI:.1f} psi): the closure pressure is below the pore pressure",
            file=source, expected="closure above pore pressure; check the pressure columns, their units and the "
                                  "decimal mark (a thousands separator read as a decimal point?)")
    impossible = ctx.get("impossible", {})
    widths = [v for v in ("width_1", "width_2", "width", "pack_width") if impossible.get(v, (0, 0))[0]]
    if widths and "pack_width" in ds and not np.isfinite(ds["pack_width"].values).any():
        raise ReductionError(
            f"the pack width is <= 0 in every record ({', '.join(widths)})", file=source,
            expected="width sensor readings above their zero offsets; check width_sensors.zero_offset_1/2 and "
                     "the width columns' units")


def record_stages(n_records: int, segments) -> np.ndarray:
    """The stage of each record: ``n`` in the ``n``-th hold (stages.csv's ``stage``), 0 on a ramp.

    >>> record_stages(6, [Segment("hold", 0, 2, 0.0, 1.0), Segment("ramp", 2, 4, 1.0, 2.0),
    ...                   Segment("hold", 4, 6, 2.0, 3.0)]).tolist()
    [1, 1, 0, 0, 2, 2]
    """
    stage = np.zeros(n_records, dtype=np.int32)
    holds = [s for s in segments if s.kind == "hold"]
    for n, seg in enumerate(holds, start=1):
        stage[seg.start:seg.stop] = n
    return stage


def _sorted(ds):
    order = np.argsort(ds["time"].values, kind="stable")
    return ds.isel(time=order) if np.any(np.diff(order) != 1) else ds


def _detect_stages(ds, config, ctx):
    """The holds and ramps of the run (:func:`labkit.reduction.stages.detect_stages` with the configuration's
    stage settings); where the stress is noisy a note in ``ctx`` says how its rate was taken."""
    how: dict = {}
    segments = detect_stages(ds["time"].values, ds["closure_stress"].values,
                             rate_window=config.si("stages", "rate_window"),
                             ramp_rate_threshold=config.si("stages", "ramp_rate_threshold"),
                             min_hold=config.si("stages", "min_hold"), info=how)
    if how.get("method") == "least-squares":
        ctx["notes"].append(f"stage detection: stress noise {how['noise_pa'] / PSI:.1f} psi, so the stress rate is "
                            f"the least-squares slope over {how['window_s'] / 60:.1f} min windows")
    return segments


def _final_records(ds, segments, config, stage, meta, records_writer):
    """The record checks; then every per-record variable is final, and records.nc can be finished
    (``records_writer.complete``) while the holds are summarised.  Returns ``(RecordChecks, qc_flags)``."""
    done = record_checks(ds, segments, config)
    flags = record_variable(done.flags, {"long_name": "QC flags per record",
                                         "flag_masks": np.array(list(FLAGS.values()), dtype=np.int32),
                                         "flag_meanings": " ".join(FLAGS)})
    complete = getattr(records_writer, "complete", None)
    if complete is not None:
        final = ds.copy(deep=False)  # ds itself may be read meanwhile by the summaries
        final["stage"], final["qc_flags"] = stage, flags
        complete(final, meta)
    return done, flags


def _stage_table_and_flags(ds, segments, config, ctx, stage, meta, records_writer, executor, checks_executor=None):
    """The stage table and the record checks: one after the other, or the checks in ``checks_executor``
    (default ``executor``) while this thread summarises the holds (those after the first through
    ``executor``, when given).  Returns ``(stages, findings, RecordChecks, qc_flags)``."""
    checks_executor = checks_executor if checks_executor is not None else executor
    if checks_executor is None:
        done, flags = _final_records(ds, segments, config, stage, meta, records_writer)
        return (*summarise_stages(ds, segments, config, ctx), done, flags)
    pending = checks_executor.submit(_final_records, ds, segments, config, stage, meta, records_writer)
    try:
        stages, findings = summarise_stages(ds, segments, config, ctx, executor=executor)
    except BaseException:
        pending.cancel()
        wait([pending])
        raise
    return (stages, findings, *pending.result())


def reduce_run(ds, metadata, config, *, viscosity_method=None, salinity=None, outputs=("records", "stages", "qc"),
               records_writer: RecordsWriter | None = None, executor: Executor | None = None,
               checks_executor: Executor | None = None):
    """The whole chain: records -> stages -> QC, computing only what ``outputs`` need.

    Parameters
    ----------
    ds : xarray.Dataset
        The records as :func:`labkit.io.read_log` returns them (SI, on ``time``).
    metadata : dict
        The ingest metadata (``source`` names the log in errors).
    config : labkit.config.RunConfig
        The run configuration.
    viscosity_method, salinity : str, float, optional
        Override the configuration's fluid settings (salinity [wt %]).
    outputs : iterable of str
        Any of ``"records"``, ``"stages"``, ``"qc"``, or ``"stage_boundaries"`` alone (which
        needs only the net stress: no viscosity, no permeability).
    records_writer : RecordsWriter, optional
        Gets the records as they become final: ``records_writer.begin(ds)`` once the channels
        are (sorted, the lab's own results renamed), ``records_writer.add(ds)`` once every
        per-record variable but ``qc_flags`` is, so the caller can write records.nc while the run
        is reduced.  Not called for ``"stage_boundaries"``.  Finishing or aborting the write is
        the caller's (see :class:`RecordsWriter`).
    executor : concurrent.futures.Executor, optional
        Summarises the holds after the first (:func:`labkit.reduction.summary.summarise_stages`)
        and, unless ``checks_executor`` is given, runs the record checks (``qc_flags``) meanwhile;
        it must run its calls in this process (a thread pool).  None (the default) summarises
        them one after another in this thread.  The stage table and qc.json are
        the same either way.
    checks_executor : concurrent.futures.Executor, optional
        Runs the record checks while this thread summarises the holds (one thread is enough);
        None (the default): ``executor``, else this thread first.  The outputs are the same.

    Returns
    -------
    ReductionResult

    Raises
    ------
    labkit.errors.ReductionError
        When a needed channel is missing or the run cannot be right (:func:`refuse_impossible`).
    """
    outputs = set(outputs)
    only_boundaries = outputs <= {"stage_boundaries"}
    targets = ("closure_stress",) if only_boundaries else ("closure_stress", "conductivity")
    ds = keep_lab_results(_sorted(ds))
    if records_writer is not None and not only_boundaries:
        records_writer.begin(ds)
    ds, ctx = reduce_records(ds, config, targets, viscosity_method=viscosity_method, salinity=salinity,
                             source=metadata.get("source"))
    refuse_impossible(ds, ctx, config, metadata.get("source"))
    if records_writer is not None and not only_boundaries:
        records_writer.add(ds)
    segments = _detect_stages(ds, config, ctx)
    seg_table = _segment_table(ds, segments)
    if only_boundaries:
        return ReductionResult(ds, None, {"segments": seg_table}, {**metadata, "steps": ctx["steps"]}, segments)
    meta = {**metadata, "steps": ctx["steps"], "viscosity_method": ctx.get("viscosity_method_used")}
    stage = record_variable(record_stages(ds.sizes["time"], segments),
                            {"long_name": "stage (hold) of the record, as stages.csv numbers them; 0 off a hold"})

    stages, findings, done, flags = _stage_table_and_flags(ds, segments, config, ctx, stage, meta, records_writer,
                                                           executor, checks_executor)
    checks, qc_findings, _ = stage_checks(done, stages)
    findings = _stage_findings(ds, segments, config) + findings + qc_findings
    findings += [finding("note", "info", None, note) for note in ctx["notes"]]
    ds["stage"], ds["qc_flags"] = stage, flags
    qc = {
        "standard": QC_STANDARD,
        "checks": checks,
        "findings": findings,
        "segments": seg_table,
        "holds": _hold_table(seg_table, stages),
        "ramps": measure_ramps(ds, segments, config),
        "viscosity_method": ctx.get("viscosity_method_used"),
        "counts": {sev: sum(1 for f in findings if f["severity"] == sev) for sev in ("error", "warning", "info")},
    }
    qc.update(ctx.get("qc_sections", {}))  # sections added by stage-column providers (uncertainty budgets, ...)
    return ReductionResult(ds if "records" in outputs or "qc" in outputs else None, stages, qc, meta, segments)
