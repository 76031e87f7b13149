"""Processing one log file end to end: read, reduce, write ``records.nc``, ``stages.csv``, ``qc.json``.

The CLI (``labkit process``), the catalog's batch reprocessing and the dashboard
all call :func:`process_file`; the raw file is only ever read.
"""
from __future__ import annotations

from labkit.constants import LABKIT_VERSION
from labkit.errors import ConfigError, LabkitError, StorageError
from labkit.runfolder.outputs import (
    DERIVED_FILES,
    MANIFEST_NAME,
    OUTPUT_FILES,
    check_out_dir,
    default_out_dir,
    record_files,
    records_attributes,
    remember_digest,
    retire_derived,
    run_inputs,
    write_outputs,
)
from labkit.config import load_config, RunConfig
from labkit.storage import FolderLock, output_failure
from labkit.io import BackgroundNetcdf, load_column_map, parse_header_cell
from labkit import errors as _args

__all__ = ["process_file", "no_permeability_reason", "summary_executor", "record_checks_executor",
           "THREADED_SUMMARY_MIN_RECORDS"]

#: logs of at least this many records have their holds summarised in a thread pool
#: (:func:`summary_executor`; numpy releases the GIL in the window statistics)
THREADED_SUMMARY_MIN_RECORDS = 1_000_000
#: the most threads that summarise holds
SUMMARY_THREADS = 4


def summary_executor(n_records: int):
    """A thread pool for :func:`labkit.reduction.reduce_run`'s hold summaries and record checks when
    a log of ``n_records`` records is large enough (:data:`THREADED_SUMMARY_MIN_RECORDS`) and the
    machine has two cores to spare for it beside the one that writes and hashes records.nc, else
    None (the holds in the calling thread; the record checks beside them, :func:`record_checks_executor`).
    Shut it down after use.

    On two cores a pool for the holds does not pay: the records.nc thread has the second core, and
    glibc gives every other thread its own arena, whose blocks of a log's length are mapped afresh
    each time (their page faults cost more CPU than the threads save; benchmarks/RESULTS.md)."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    workers = min(SUMMARY_THREADS, (os.cpu_count() or 1) - 1)
    if n_records < THREADED_SUMMARY_MIN_RECORDS or workers < 2:
        return None
    return ThreadPoolExecutor(workers, thread_name_prefix="labkit-stages")


def record_checks_executor(n_records: int, summaries):
    """A one-thread pool for :func:`labkit.reduction.reduce_run`'s record checks where
    :func:`summary_executor` gave none (``summaries`` is None) to a log of at least
    :data:`THREADED_SUMMARY_MIN_RECORDS` records on a machine of two or more cores, else None.
    Shut it down after use.

    The checks then run beside the hold summaries in the calling thread: the records.nc thread
    has finished its share before the summaries do (at 9M records on two cores, 3.6 s of its CPU
    against the calling thread's 4.3 s), so the checks fill the gap (benchmarks/RESULTS.md)."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    if summaries is not None or n_records < THREADED_SUMMARY_MIN_RECORDS or (os.cpu_count() or 1) < 2:
        return None
    return ThreadPoolExecutor(1, thread_name_prefix="labkit-checks")


def _column_map_use(column_map, meta, label):
    """An explicit column map must be used: an error when none of its headers is in the log,
    an ingest warning naming the entries that matched no column."""
    keys = list((column_map or {}).get("columns", {})) + list((column_map or {}).get("ignore", []))
    if not keys:
        return
    present: set[str] = set()
    for col in meta.get("columns", []):
        header = str(col.get("header", "")).strip().strip('"').strip()
        present.update((header, parse_header_cell(header)[0]))
    unused = [k for k in keys if k not in present]
    if len(unused) == len(keys):
        shown = ", ".join(repr(k) for k in keys[:5]) + (" ..." if len(keys) > 5 else "")
        raise ConfigError(f"none of the column map's headers ({shown}) is a column of {meta.get('source', 'the log')}",
                          file=label, expected="the log's header cells as written, e.g. "
                          + ", ".join(repr(c.get("header")) for c in meta.get("columns", [])[:3]))
    if unused:
        meta.setdefault("warnings", []).append(
            f"column map entries not found in the header: {', '.join(repr(k) for k in unused)}")


def _options(log_path, config, column_map, viscosity_method, salinity, progress, data):
    """:func:`process_file`'s arguments checked (a TypeError for a wrong Python type) and read:
    ``(RunConfig, column map or None, the map's label)``."""
    import os


    _args.need_path("log_path", log_path, optional=data is not None)
    _args.need_type("config", config, (str, os.PathLike, RunConfig, dict), "a path, a RunConfig or a dict")
    _args.need_type("column_map", column_map, (str, os.PathLike, dict), "a path or a dict")
    _args.need_type("viscosity_method", viscosity_method, str, "a str")
    _args.need_real("salinity", salinity, finite=False)  # finiteness: the configuration names the key
    _args.need_callable("progress", progress)
    _args.need_type("data", data, (bytes, bytearray, memoryview), "bytes")
    if isinstance(config, dict):
        config = RunConfig.from_dict(config)
    if isinstance(config, (str, os.PathLike)):
        config = load_config(config)
    config = config or RunConfig.from_dict({})
    if viscosity_method:
        config = config.override("fluid", "viscosity_method", viscosity_method)
    if salinity is not None:
        config = config.override("fluid", "salinity_wt_percent", float(salinity))
    map_label = "column map"
    if isinstance(column_map, (str, os.PathLike)):
        map_label, column_map = str(column_map), load_column_map(column_map)
    return config, column_map, map_label


def process_file(log_path, *, config=None, out_dir=None, viscosity_method=None, salinity=None,
                 skip_bad_rows=False, column_map=None, decimal=None, write=True, data=None, name=None,
                 compress=False, sheet=None, progress=None, max_decompressed_mb=None):
    """Read and reduce one log; write the four output files unless ``write`` is False.

    ``progress(step)``, when given, is called with "reading", "reducing", "writing" and "done"
    (the CLI's terminal progress). ``max_decompressed_mb`` caps what a ``.gz`` or ``.xlsx`` log may
    expand to (:func:`labkit.io.read_log`; None: ``LABKIT_MAX_DECOMPRESSED_MB``, else 2048 MB).

    ``config`` is a :class:`labkit.config.RunConfig` or the path of a run configuration;
    ``column_map`` a mapping or the path of a column map. Options given explicitly never
    fail silently: an unreadable file is a :class:`~labkit.errors.ConfigError` (or
    ``IngestError``), a column map none of whose headers is in the log an error, one with
    entries that match no column an ingest warning. Returns ``(result, out_dir)`` with a
    :class:`labkit.reduction.ReductionResult` (``out_dir`` None when ``write`` is False).

    The folder is written as one unit: under its :class:`labkit.storage.FolderLock` (a second
    writer of the same folder waits briefly, then gets a StorageError), temporaries of killed
    writers removed, the derived files of an earlier run (validation, reports, comparisons)
    put into ``superseded/<time>/`` (listed in ``result.metadata["superseded"]``), and
    ``manifest.json`` written last. No input (the log, the configuration, the column map) may be
    one of the files the folder would hold.
    """
    from labkit.io import read_log

    config, column_map, map_label = _options(log_path, config, column_map, viscosity_method, salinity, progress,
                                             data)
    out = None
    if write:  # checked before the log is read: a bad folder fails at once, and nothing is left behind
        from labkit.storage import refuse_overwrite

        out = check_out_dir(out_dir if out_dir else default_out_dir(log_path))
        refuse_overwrite([log_path if data is None else None, config.source if config.source else None,
                          map_label if map_label != "column map" else None], [out],
                         OUTPUT_FILES + DERIVED_FILES + (MANIFEST_NAME,))
    progress = progress or (lambda step: None)
    progress("reading")
    ds, meta = read_log(log_path, column_map=column_map, decimal=decimal, skip_bad_rows=skip_bad_rows,
                        data=data, name=name, sheet=sheet, max_decompressed_mb=max_decompressed_mb)
    _column_map_use(column_map, meta, map_label)
    if not write:
        return _reduce(ds, meta, config, None, compress, log_path, progress)

    if out is None:  # made above when writing
        raise StorageError("no output folder to write to")
    created = not out.exists()
    try:
        with FolderLock(out, command="labkit process"):
            return _reduce(ds, meta, config, out, compress, log_path, progress)
    except BaseException:
        if created:  # a failed first write leaves no folder behind
            _remove_if_empty(out)
        raise


def _remove_if_empty(folder) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def _reduce(ds, meta, config, out, compress, log_path, progress):
    """Reduce the records read and, with ``out`` (its lock held), write the run folder."""
    from labkit.reduction import reduce_run

    write = out is not None
    progress("reducing")
    records_writer = _RecordsWriter(out, compress, meta, config) if write else None
    executor = summary_executor(ds.sizes["time"])
    checks = record_checks_executor(ds.sizes["time"], executor)
    try:
        result = reduce_run(ds, meta, config, records_writer=records_writer, executor=executor,
                            checks_executor=checks)
    except LabkitError as exc:  # a reduction error names the log it comes from
        if records_writer is not None:
            records_writer.abort()
        if not exc.file:
            exc.file = meta.get("source") or str(log_path)
        raise
    except BaseException:
        if records_writer is not None:
            records_writer.abort()
        raise
    finally:
        for pool in (executor, checks):
            if pool is not None:
                pool.shutdown(cancel_futures=True)
    result.metadata.update(labkit_version=LABKIT_VERSION, config=config.to_dict(), config_hash=config.hash(),
                           config_source=config.source)
    if not write:
        progress("done")
        return result, None
    progress("writing")
    if out is None or records_writer is None:  # both made above when writing
        raise StorageError("no output folder to write to")
    try:
        out.mkdir(parents=True, exist_ok=True)
        moved = retire_derived(out, f"the run was re-processed from {meta.get('source')} (sha256 {meta['sha256']})")
        if moved:
            result.metadata["superseded"] = [str(p) for p in moved]
        write_outputs(result, meta, config, out, compress, records_writer)
        record_files(out, OUTPUT_FILES, "process", run_inputs(meta, config, log_path), fresh=True)
    except OSError as exc:  # disk full, permissions changed meanwhile, ...
        raise output_failure(exc, out) from None
    finally:
        records_writer.abort()  # a no-op once finished; removes the temporary file after a failure
    progress("done")
    return result, out


class _RecordsWriter:
    """records.nc written in the background while the run is reduced (a
    :class:`labkit.reduction.result.RecordsWriter` over :class:`labkit.io.BackgroundNetcdf`); a
    failure to begin (the folder went away) is a :class:`StorageError` naming the folder.

    Once every per-record variable is final (:meth:`complete`), the file gets its attributes
    (:func:`labkit.runfolder.outputs.records_attributes` of the log's ``meta`` and ``config``) and
    is closed and hashed in the writer's thread while the holds are summarised; the manifest takes
    that sha256 (:func:`labkit.runfolder.outputs.remember_digest`)."""

    def __init__(self, out, compress, meta, config):
        self.out, self.meta, self.config = out, meta, config
        self.writer = BackgroundNetcdf(out / "records.nc", compress, digest=True)

    def begin(self, ds):
        """The channels are final: start the write."""
        try:
            self.writer.begin(ds)
        except OSError as exc:
            raise output_failure(exc, self.out) from None

    def add(self, ds):
        """The derived variables are final: queue those added since :meth:`begin`."""
        self.writer.add(ds)

    def complete(self, ds, metadata):
        """Every per-record variable is final: the attributes too, so the file can be closed."""
        attrs = {**ds.attrs, **records_attributes(self.meta, self.config, metadata.get("viscosity_method"))}
        self.writer.complete(ds, attrs)

    def finish(self, ds):
        self.writer.finish(ds)
        if self.writer.digest is not None:
            remember_digest(self.writer.path, self.writer.digest)

    def abort(self):
        self.writer.abort()


#: the QC checks whose findings say why a record or a stage has no permeability: no stage found, records
#: without an input of the permeability, a flow or a differential pressure at or below its resolution
NO_PERMEABILITY_CHECKS = ("stages", "missing_values", "differential_pressure", "flow_rate")


def no_permeability_reason(result) -> str | None:
    """Why no stage of ``result`` has a permeability, in words, or None when one has.

    The reason is a channel of the permeability's inputs without any value, where the brine is
    not liquid the state and the boiling point (:func:`labkit.fluids.water.liquid_range_finding`),
    and the findings of the checks :data:`NO_PERMEABILITY_CHECKS` (chosen by their check name).
    """
    import numpy as np

    stages = result.stages
    k = stages["permeability_D"].to_numpy(dtype=float) if "permeability_D" in stages else np.empty(0)
    if np.isfinite(k).any():
        return None
    reasons = []
    records = result.records
    inputs = ("flow_rate", "differential_pressure", "viscosity", "pack_width")
    empty = [name for name in inputs if name in records and not np.isfinite(records[name].values).any()]
    missing = [name for name in inputs if name not in records]
    if empty or missing:
        reasons.append("no value in " + ", ".join(empty + missing) + " (every record)")
    if "temperature" in records and "pore_pressure_abs" in records:
        from labkit.fluids.water import liquid_range_finding

        steam = liquid_range_finding(records["temperature"].values, records["pore_pressure_abs"].values)
        if steam:
            reasons.append(steam)
    reasons += [f["message"] for f in result.qc.get("findings", [])
                if f.get("check") in NO_PERMEABILITY_CHECKS and f.get("severity") in ("warning", "info")]
    if not len(stages):
        reasons.insert(0, "no stage was found")
    return "; ".join(reasons[:3]) or "no record has every input of the permeability"
