"""Processing one log file end to end: read, reduce, write ``records.nc``, ``stages.csv``, ``qc.json``.

The CLI (``labkit process``), the catalog's batch reprocessing and the dashboard
all call :func:`process_file`; the raw file is only ever read.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import __version__

__all__ = ["process_file", "default_out_dir", "format_stage_table", "OUTPUT_FILES", "load_processed",
           "load_outputs", "check_out_dir", "validate_run", "report_run", "RunDataError", "model_parameters"]

OUTPUT_FILES = ("records.nc", "stages.csv", "qc.json", "run.json")


from .errors import LabkitError, RunDataError, StorageError  # noqa: E402 - re-exported


def default_out_dir(log_path) -> Path:
    """``<log folder>/<log name without extensions>_processed``."""
    p = Path(log_path)
    name = p.name
    for suffix in (".gz", ".csv", ".tsv", ".txt", ".dat"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
    return p.parent / f"{name}_processed"


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return None if not np.isfinite(value) else float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def _clean(obj):
    """Replace NaN/inf by None so that qc.json is strict JSON."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


#: Virtual file systems an output folder can never be in.
_VIRTUAL_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))


def check_out_dir(path) -> Path:
    """``path`` as an output folder, checked without creating anything: a :class:`StorageError` naming it
    when it is an existing file, lies in /proc, /sys or /dev, or its nearest existing folder is
    not writable.

    >>> check_out_dir("/proc/self/out")
    Traceback (most recent call last):
    ...
    labkit.errors.StorageError: /proc/self/out: output folder on a virtual file system; expected a folder on a disk
    """
    import os

    out = Path(path)
    resolved = Path(os.path.abspath(out))
    if any(resolved == root or root in resolved.parents for root in _VIRTUAL_ROOTS):
        raise StorageError("output folder on a virtual file system", file=out, expected="a folder on a disk")
    probe = resolved
    try:
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
    except OSError as exc:  # a name too long, a loop of links, ...
        raise StorageError(f"cannot use the output folder: {exc.strerror or exc}", file=out) from None
    if not probe.is_dir():
        what = "is an existing file" if probe == resolved else f"lies under {probe}, which is a file"
        raise StorageError(f"output folder {what}", file=out, expected="a folder (or a name for a new one)")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise StorageError(f"output folder not writable{'' if probe == resolved else f' ({probe} is read-only)'}",
                           file=out, expected="a folder you can write to (--out DIR)")
    return out


def _column_map_use(column_map, meta, label):
    """An explicit column map must be used: an error when none of its headers is in the log,
    an ingest warning naming the entries that matched no column."""
    from .errors import ConfigError
    from .io import parse_header_cell

    keys = list((column_map or {}).get("columns", {})) + list((column_map or {}).get("ignore", []))
    if not keys:
        return
    present = set()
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


def process_file(log_path, *, config=None, out_dir=None, viscosity_method=None, salinity=None,
                 skip_bad_rows=False, column_map=None, decimal=None, write=True, data=None, name=None,
                 compress=False, sheet=None, progress=None):
    """Read and reduce one log; write the four output files unless ``write`` is False.

    ``progress(step)``, when given, is called with "reading", "reducing", "writing" and "done"
    (the CLI's terminal progress).

    ``config`` is a :class:`labkit.config.RunConfig` or the path of a run configuration;
    ``column_map`` a mapping or the path of a column map. Options given explicitly never
    fail silently: an unreadable file is a :class:`~labkit.errors.ConfigError` (or
    ``IngestError``), a column map none of whose headers is in the log an error, one with
    entries that match no column an ingest warning. Returns ``(result, out_dir)`` with a
    :class:`labkit.reduction.ReductionResult` (``out_dir`` None when ``write`` is False).
    """
    import os

    from .config import RunConfig, load_config
    from .io import load_column_map, read_log
    from .reduction import reduce_run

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
    out = None
    if write:  # checked before the log is read: a bad folder fails at once, and nothing is left behind
        out = check_out_dir(out_dir if out_dir else default_out_dir(log_path))
    progress = progress or (lambda step: None)
    progress("reading")
    ds, meta = read_log(log_path, column_map=column_map, decimal=decimal, skip_bad_rows=skip_bad_rows,
                        data=data, name=name, sheet=sheet)
    _column_map_use(column_map, meta, map_label)
    progress("reducing")
    records_writer = _RecordsWriter(out, compress) if write else None
    try:
        result = reduce_run(ds, meta, config, on_records=records_writer.start if write else None)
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
    result.metadata.update(labkit_version=__version__, config=config.to_dict(), config_hash=config.hash(),
                           config_source=config.source)
    if not write:
        progress("done")
        return result, None
    progress("writing")
    try:
        out.mkdir(parents=True, exist_ok=True)
        _write_outputs(result, meta, config, out, compress, records_writer)
    except OSError as exc:  # disk full, permissions changed meanwhile, ...
        raise StorageError(f"cannot write the outputs: {exc.strerror or exc}", file=out) from None
    finally:
        records_writer.abort()  # a no-op once finished; removes the temporary file after a failure
    progress("done")
    return result, out


class _RecordsWriter:
    """records.nc begun in the background once the records are final (:class:`labkit.io.BackgroundNetcdf`);
    a failure to start (the folder went away) is a :class:`StorageError` naming the folder."""

    def __init__(self, out, compress):
        from .io import BackgroundNetcdf

        self.out, self.writer, self.started = out, BackgroundNetcdf(out / "records.nc", compress), False

    def start(self, ds):
        """Called by ``reduce_run`` as its records become final: the first call starts the write,
        later ones queue the variables added since."""
        try:
            if self.started:
                self.writer.add(ds)
            else:
                self.started = True
                self.writer.start(ds)
        except OSError as exc:
            raise StorageError(f"cannot write the outputs: {exc.strerror or exc}", file=self.out) from None

    def finish(self, ds):
        self.writer.finish(ds)

    def abort(self):
        self.writer.abort()


def _write_outputs(result, meta, config, out, compress, records_writer=None):
    """records.nc, stages.csv, qc.json, run.json into ``out`` (each written atomically; records.nc
    finished by ``records_writer`` when it was begun in the background)."""
    from .io import atomic_write_text, write_csv, write_netcdf

    records = result.records
    records.attrs.update(
        title="labkit reduced conductivity records",
        Conventions="CF-1.8",
        labkit_version=__version__,
        source=meta["source"],
        source_sha256=meta["sha256"],
        config_hash=config.hash(),
        config=json.dumps(config.to_dict(), default=str),
        viscosity_method=result.metadata.get("viscosity_method") or "",
        ingest_metadata=json.dumps(_clean(meta), default=_json_default),
    )
    if records_writer is not None:
        records_writer.finish(records)
    else:
        write_netcdf(records, out / "records.nc", compress=compress)
    write_csv(result.stages, out / "stages.csv", sync=False)  # derived outputs: no fsync (as records.nc)
    qc = dict(result.qc)
    qc.update(source=meta["source"], source_sha256=meta["sha256"], labkit_version=__version__,
              config_hash=config.hash(), skipped_rows=meta.get("skipped_rows", []),
              ingest_warnings=meta.get("warnings", []))
    atomic_write_text(out / "qc.json", json.dumps(_clean(qc), indent=2, default=_json_default) + "\n", sync=False)
    run_info = {
        "source": meta["source"], "sha256": meta["sha256"], "row_count": meta["row_count"],
        "labkit_version": __version__, "config": config.to_dict(), "config_hash": config.hash(),
        "config_source": config.source, "viscosity_method": result.metadata.get("viscosity_method"),
        "steps": result.metadata.get("steps"), "ingest": {k: meta[k] for k in (
            "encoding", "delimiter", "decimal", "header_line", "time_format", "columns", "warnings", "preamble")
            if k in meta},
    }
    atomic_write_text(out / "run.json", json.dumps(_clean(run_info), indent=2, default=_json_default) + "\n",
                      sync=False)


def load_outputs(out_dir):
    """The outputs of :func:`process_file` read back from ``out_dir``: a ``ReductionResult``.

    ``records`` (``records.nc``, loaded into memory), ``stages`` (``stages.csv``), ``qc``
    (``qc.json``) and ``metadata`` (``run.json``). A missing or unreadable file is a
    :class:`~labkit.errors.RunDataError` naming it.
    """
    import pandas as pd
    import xarray as xr

    from .reduction import ReductionResult

    out = Path(out_dir)
    missing = [f for f in OUTPUT_FILES if not (out / f).is_file()]
    if missing:
        raise RunDataError(f"{out}: not a complete processed run (missing {', '.join(missing)})",
                           expected="a folder written by 'labkit process'")
    try:
        with xr.open_dataset(out / "records.nc") as ds:
            records = ds.load()
    except (OSError, ValueError) as exc:
        raise RunDataError(f"unreadable netCDF: {exc}", file=out / "records.nc") from None
    try:
        stages = pd.read_csv(out / "stages.csv")
    except (OSError, ValueError) as exc:
        raise RunDataError(f"unreadable stages table: {exc}", file=out / "stages.csv") from None
    docs = {}
    for name in ("qc.json", "run.json"):
        try:
            docs[name] = json.loads((out / name).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise RunDataError(f"not valid JSON: {exc}", file=out / name) from None
    return ReductionResult(records, stages, docs["qc.json"], docs["run.json"])


def format_stage_table(stages, units=None) -> str:
    """The stage table as text for the terminal (moved to :func:`labkit.display.format_stage_table`)."""
    from .display import format_stage_table as _format

    return _format(stages, units)


def _sha256(path) -> str:
    from .storage import sha256_of

    return sha256_of(path)


def load_processed(path):
    """A processed run: a folder written by ``labkit process`` or a ``stages.csv``.

    Returns ``(stages DataFrame, qc dict or None, run dict or None, inputs [(label, sha256)])``.
    ``qc.json`` and ``run.json`` are looked for beside the stages file.
    """
    import pandas as pd

    p = Path(path)
    stages_path = p / "stages.csv" if p.is_dir() else p
    if not stages_path.exists():
        raise RunDataError(f"{p}: no stages.csv there; expected a folder written by 'labkit process' or a stages.csv")
    try:
        stages = pd.read_csv(stages_path)
    except Exception as exc:
        raise RunDataError(f"{stages_path}: unreadable stages table: {exc}") from None
    need = {"closure_stress_psi"}
    if not need <= set(stages.columns) or not ({"permeability_D", "width_mm", "conductivity_mDft"} & set(stages.columns)):
        raise RunDataError(f"{stages_path}: expected columns closure_stress_psi and permeability_D/width_mm/"
                           f"conductivity_mDft (found {', '.join(stages.columns)})")
    inputs = [(stages_path.name, _sha256(stages_path))]
    docs = {}
    for name in ("qc.json", "run.json"):
        f = stages_path.parent / name
        if f.exists():
            try:
                docs[name] = json.loads(f.read_text(encoding="utf-8"))
                inputs.append((name, _sha256(f)))
            except ValueError as exc:
                raise RunDataError(f"{f}: not valid JSON: {exc}") from None
    return stages, docs.get("qc.json"), docs.get("run.json"), inputs


# validate/report workflows live in labkit.validating; re-exported here (contract), imported when first
# used so that ``labkit process`` does not load them
_VALIDATING = ("_against", "model_parameters", "report_run", "resolve_model", "validate_run")


def __getattr__(name):
    if name in _VALIDATING:
        from . import validating

        return getattr(validating, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
