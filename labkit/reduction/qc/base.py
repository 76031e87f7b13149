"""The QC check registry: each check one small function, run by one short loop.

A check is registered with its name, the per-record variables it needs and the per-record
flag (a key of :data:`FLAGS`) it sets::

    @register_check("width_sensors", needs=("width_1", "width_2"), flag="width_sensors_disagree")
    def _width_sensors(ctx: QCContext) -> CheckResult: ...

It returns a :class:`CheckResult`: status ``pass``/``fail``/``skipped``, a detail that states
the measured value next to the criterion ("max |w1 - w2| = 0.040 mm <= 0.1 mm"), its findings
and optionally the mask of the records it flags. :func:`run_checks` runs the registry in order;
a check whose variables are missing is ``skipped`` with the reason, and never called.

A check that reads the stage table (``ctx.stages``) is registered with ``stage_table=True`` and
sets no flag: the per-record flags are then final before the holds are summarised
(:func:`record_checks`, then :func:`stage_checks`), so records.nc can be finished while the stage
table is computed.  qc.json lists the checks in registry order either way.
Thresholds come from the run configuration (section ``[qc]`` unless stated).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from collections.abc import Callable

import numpy as np

from labkit.reduction.physics import FLAGS

__all__ = ["CheckResult", "Check", "QCContext", "CHECKS", "register_check", "run_checks", "record_checks",
           "stage_checks", "RecordChecks", "finding", "first_line", "STATUSES"]

STATUSES = ("pass", "fail", "skipped")


def finding(check, severity, stage, message, **extra):
    """A finding: ``{"check", "severity" (error|warning|info), "stage", "message", ...extra}``."""
    f = {"check": check, "severity": severity, "stage": stage, "message": message}
    f.update({k: v for k, v in extra.items() if v is not None})
    return f


def first_line(ds, mask, offset=0):
    """Raw line of the first record where ``mask`` is true (``offset``: index of mask[0]), or None."""
    idx = np.flatnonzero(mask)
    if idx.size == 0 or "source_line" not in ds:
        return None
    return int(ds["source_line"].values[offset + idx[0]])


@dataclass
class CheckResult:
    """What a check found: status, a detail with the measured value and the criterion, findings.

    ``mask`` (bool per record, optional) marks the records that get the check's flag;
    ``value`` is the headline measured value (in the unit the detail states).
    """

    status: str
    detail: str
    findings: list = field(default_factory=list)
    mask: np.ndarray | None = None
    value: float | None = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"check status must be one of {STATUSES}, not {self.status!r}")


@dataclass(frozen=True)
class Check:
    """A registered check: ``func(ctx) -> CheckResult`` needing ``needs``, setting ``flag``."""

    name: str
    func: Callable
    needs: tuple = ()
    flag: str | None = None
    skip_reason: str | None = None
    stage_table: bool = False


class _StageTableNotYet:
    """``QCContext.stages`` while the record checks run: any use names the check's registration."""

    def _refuse(self, *args, **kwargs):
        raise RuntimeError("a QC check read the stage table before the holds were summarised: register it "
                           "with register_check(..., stage_table=True)")

    __getattr__ = __getitem__ = __len__ = __bool__ = __contains__ = __iter__ = _refuse


@dataclass
class QCContext:
    """What every check sees: the reduced records, the segments and stages, the configuration.

    ``flags`` are the per-record flags set so far (checks run in registry order).
    """

    ds: object  # xarray.Dataset, time-sorted
    segments: list
    stages: object  # pandas.DataFrame
    config: object  # labkit.config.RunConfig
    flags: np.ndarray

    @property
    def time(self):
        return self.ds["time"].values

    @property
    def holds(self):
        return [s for s in self.segments if s.kind == "hold"]

    def qc(self, key):
        """A ``[qc]`` threshold in SI (a quantity) or as given (a plain number)."""
        try:
            value = self.config.si("qc", key)
        except KeyError:
            value = self.config.get("qc", key)
        return value


#: name -> Check, in the order they run and are listed in qc.json.
CHECKS: dict[str, Check] = {}


def register_check(name, *, needs=(), flag=None, skip_reason=None, stage_table=False):
    """Register ``func(ctx) -> CheckResult`` as the check ``name`` (a decorator).

    ``needs``: per-record variables that must be in the records (else the check is skipped with
    ``skip_reason`` or "no <variables> in the records"); ``flag``: the key of :data:`FLAGS` set
    on the records of the result's ``mask``; ``stage_table``: the check reads ``ctx.stages``
    (it runs after the holds are summarised, and may set no flag).
    """
    if flag is not None and flag not in FLAGS:
        raise ValueError(f"unknown QC flag {flag!r}; known: {', '.join(FLAGS)}")
    if stage_table and flag is not None:
        raise ValueError(f"QC check {name!r} reads the stage table, so it cannot set a per-record flag "
                         "(the flags are final before the stage table is)")

    def decorate(func):
        CHECKS[name] = Check(name, func, tuple(needs), flag, skip_reason, bool(stage_table))
        return func

    return decorate


def _entry(name, result: CheckResult) -> dict:
    entry = {"check": name, "status": result.status, "detail": result.detail}
    if result.value is not None and np.isfinite(result.value):
        entry["value"] = float(result.value)
    return entry


@dataclass
class RecordChecks:
    """The record checks done (:func:`record_checks`): ``flags`` are final; the stage-table checks
    are still to run (:func:`stage_checks`)."""

    ds: object
    segments: list
    config: object
    flags: np.ndarray
    checks: dict
    done: dict  # check name -> (entry, findings)


def _run_one(check, ctx):
    missing = [v for v in check.needs if v not in ctx.ds]
    if missing:
        reason = check.skip_reason or f"no {', '.join(missing)} in the records"
        return _entry(check.name, CheckResult("skipped", reason)), []
    result = check.func(ctx)
    if result.mask is not None and check.flag is not None:
        ctx.flags[np.asarray(result.mask, dtype=bool)] |= FLAGS[check.flag]
    return _entry(check.name, result), list(result.findings)


def record_checks(ds, segments, config, checks=None) -> RecordChecks:
    """Run the checks that need no stage table; the per-record flags are final after it.

    Records outside every hold get the ``not_in_hold`` flag; each check's mask sets its flag.
    """
    n = ds.sizes["time"]
    flags = np.zeros(n, dtype=np.int32)
    in_hold = np.zeros(n, dtype=bool)
    for s in segments:
        if s.kind == "hold":
            in_hold[s.start:s.stop] = True
    flags[~in_hold] |= FLAGS["not_in_hold"]
    checks = dict(checks or CHECKS)
    ctx = QCContext(ds, segments, _StageTableNotYet(), config, flags)
    done = {name: _run_one(check, ctx) for name, check in checks.items() if not check.stage_table}
    return RecordChecks(ds, segments, config, flags, checks, done)


def stage_checks(records: RecordChecks, stages):
    """The checks that read the stage table, after :func:`record_checks`; returns
    ``(checks, findings, flags)`` as in qc.json, every check in registry order."""
    ctx = QCContext(records.ds, records.segments, stages, records.config, records.flags)
    entries, findings = [], []
    for name, check in records.checks.items():
        entry, found = records.done[name] if name in records.done else _run_one(check, ctx)
        entries.append(entry)
        findings.extend(found)
    return entries, findings, records.flags


def run_checks(ds, segments, stages, config, checks=None):
    """Run the registered checks; returns ``(checks, findings, flags)`` as in qc.json
    (:func:`record_checks`, then :func:`stage_checks`).

    Records outside every hold get the ``not_in_hold`` flag; each check's mask sets its flag.
    """
    return stage_checks(record_checks(ds, segments, config, checks), stages)
