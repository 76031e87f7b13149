"""The processed-run folder: what ``labkit process`` writes and every later step reads.

A run folder holds ``records.nc`` (every record), ``stages.csv`` (one row per hold), ``qc.json``
(checks, findings, uncertainty budgets) and ``run.json`` (source, hashes, effective configuration).
:func:`write_outputs` writes them, :func:`load_outputs` reads all four back as a
:class:`~labkit.reduction.ReductionResult`, :func:`load_processed` reads what validation needs
(a folder or a bare ``stages.csv``). This module imports nothing above :mod:`labkit.io`.
"""
from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from labkit.constants import LABKIT_VERSION
from labkit.errors import _short, RunDataError, StorageError
from labkit.config import load_schema
from labkit.storage import file_version, folder_is_locked, FolderLock, output_failure, refuse_overwrite, sha256_of
from labkit.io import atomic_write_text, load_netcdf, write_csv, write_netcdf
from labkit.io.writers import NETCDF_LOCK

__all__ = ["OUTPUT_FILES", "default_out_dir", "check_out_dir", "write_outputs", "load_outputs", "load_processed",
           "file_sha256", "strict_json", "MANIFEST_NAME", "DERIVED_FILES", "check_manifest", "record_files",
           "retire_derived", "read_json_document", "read_run_document", "check_records_size", "RunFolderNote"]

OUTPUT_FILES = ("records.nc", "stages.csv", "qc.json", "run.json")
#: stages.csv columns that hold words (the stage kind, the stabilisation verdict, True/False)
TEXT_STAGE_COLUMNS = frozenset({"kind", "stabilisation_status", "beta_distinguishable"})
#: stages.csv columns validation and the report read as numbers, even when none of their cells is one
NUMBER_STAGE_COLUMNS = frozenset({"stage", "closure_stress_psi", "permeability_D", "width_mm", "conductivity_mDft"})


def read_stages(path):
    """``stages.csv`` as a DataFrame (pandas' number parsing; no implicit index column).

    A row with another field count than the header, or a cell that is not a number in a
    column of numbers (one in :data:`NUMBER_STAGE_COLUMNS`, or one whose other cells are
    numbers; never one in :data:`TEXT_STAGE_COLUMNS`), is a :class:`~labkit.errors.RunDataError`
    naming the file, the line and the column.
    """
    import csv
    import io

    import pandas as pd

    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RunDataError(f"unreadable stages table: {exc}", file=path) from None
    try:
        rows = csv.reader(io.StringIO(text, newline=""))
        width = len(next(rows, []))
        for line_no, row in enumerate(rows, start=2):
            if row and len(row) != width:
                raise RunDataError(f"{len(row)} fields where the header has {width}", file=path, line=line_no,
                                   expected=f"{width} comma-separated fields, as 'labkit process' writes them")
    except csv.Error as exc:
        raise RunDataError(f"unreadable stages table: {exc}", file=path) from None
    try:
        stages = pd.read_csv(io.StringIO(text), index_col=False)
    except (pd.errors.ParserError, ValueError) as exc:  # pandas' EmptyDataError is a ValueError
        raise RunDataError(f"unreadable stages table: {exc}", file=path) from None
    for name in stages.columns:
        cells = stages[name]
        if name in TEXT_STAGE_COLUMNS or pd.api.types.is_numeric_dtype(cells) or cells.isna().all():
            continue
        numbers = pd.to_numeric(cells, errors="coerce")
        bad = (cells.notna() & numbers.isna()).to_numpy()
        if not bad.any():  # numbers pandas kept as text (an integer beyond 64 bits): read as numbers
            stages[name] = numbers.astype(float)
            continue
        if name in NUMBER_STAGE_COLUMNS or numbers.notna().any():
            first = int(np.flatnonzero(bad)[0])
            raise RunDataError("not a number", file=path, line=first + 2, column=name, found=cells.iloc[first],
                               expected="a number (or an empty cell) in every row of this column")
    _check_stage_ranges(stages, path)
    return stages


#: the largest |value| of a stage quantity or its spread read from stages.csv (D, mm, mD·ft, psi)
MAX_STAGE_VALUE = 1e12
#: stages.csv columns of measured quantities: a value there is finite and above zero (the stress finite)
POSITIVE_STAGE_COLUMNS = ("permeability_D", "width_mm", "conductivity_mDft")


def _check_stage_ranges(stages, path):
    """Every measured quantity of ``stages`` finite, above zero and at most :data:`MAX_STAGE_VALUE`, its
    spreads (``_std``, ``_u``, ``_U95``) finite and >= 0, the stress finite: else a RunDataError naming
    the file, the line and the column (``labkit process`` writes a missing value as an empty cell)."""
    import pandas as pd

    checks = [("closure_stress_psi", "a finite stress in psi", lambda v: np.abs(v) <= MAX_STAGE_VALUE)]
    for name in POSITIVE_STAGE_COLUMNS:
        checks.append((name, f"a finite number above zero, at most {MAX_STAGE_VALUE:g}",
                       lambda v: (v > 0) & (v <= MAX_STAGE_VALUE)))
        for suffix in ("_std", "_u", "_U95"):
            checks.append((name + suffix, f"a finite uncertainty >= 0, at most {MAX_STAGE_VALUE:g}",
                           lambda v: (v >= 0) & (v <= MAX_STAGE_VALUE)))
    for name, expected, ok in checks:
        if name not in stages.columns:
            continue
        values = pd.to_numeric(stages[name], errors="coerce").to_numpy(dtype=float)
        with np.errstate(invalid="ignore"):
            bad = ~np.isnan(values) & ~ok(values)
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            cell = stages[name].iloc[first]
            raise RunDataError("out of range", file=path, line=first + 2, column=name,
                               found=cell.item() if hasattr(cell, "item") else cell,
                               expected=f"{expected} (or an empty cell)")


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


def strict_json(obj):
    """``obj`` with NaN and inf replaced by None, so that it serialises as strict JSON."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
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


def records_attributes(meta, config, viscosity_method) -> dict:
    """The global attributes labkit gives records.nc (added to the records' own): what it is, the
    log (``meta``, the ingest metadata), the run configuration and the viscosity method used."""
    return dict(
        title="labkit reduced conductivity records",
        Conventions="CF-1.8",
        labkit_version=LABKIT_VERSION,
        source=meta["source"],
        source_sha256=meta["sha256"],
        config_hash=config.hash(),
        config=json.dumps(config.to_dict(), default=str),
        viscosity_method=viscosity_method or "",
        ingest_metadata=json.dumps(strict_json(meta), default=_json_default),
    )


def remember_digest(path, digest) -> None:
    """Note ``(sha256, size)`` of the file just written at ``path``, so that the manifest
    (:func:`record_files`) need not read it again; kept only while its size, mtime and inode stay."""
    key, size = _file_key(Path(path), "sha256")
    if size == digest[1]:
        _remember(key, digest[0])


def write_outputs(result, meta, config, out, compress, records_writer=None):
    """records.nc, stages.csv, qc.json, run.json into ``out`` (each written atomically; records.nc
    finished by ``records_writer`` when it was begun in the background)."""
    records = result.records
    records.attrs.update(records_attributes(meta, config, result.metadata.get("viscosity_method")))
    if records_writer is not None:
        records_writer.finish(records)
    else:
        write_netcdf(records, out / "records.nc", compress=compress)
    write_csv(result.stages, out / "stages.csv", sync=False)  # derived outputs: no fsync (as records.nc)
    qc = dict(result.qc)
    qc.update(source=meta["source"], source_sha256=meta["sha256"], labkit_version=LABKIT_VERSION,
              config_hash=config.hash(), skipped_rows=meta.get("skipped_rows", []),
              ingest_warnings=meta.get("warnings", []))
    atomic_write_text(out / "qc.json", json.dumps(strict_json(qc), indent=2, default=_json_default) + "\n", sync=False)
    run_info = {
        "source": meta["source"], "sha256": meta["sha256"], "row_count": meta["row_count"],
        "labkit_version": LABKIT_VERSION, "config": config.to_dict(), "config_hash": config.hash(),
        "config_source": config.source, "viscosity_method": result.metadata.get("viscosity_method"),
        "steps": result.metadata.get("steps"), "ingest": {k: meta[k] for k in (
            "encoding", "delimiter", "decimal", "header_line", "time_format", "columns", "warnings", "preamble")
            if k in meta},
    }
    atomic_write_text(out / "run.json", json.dumps(strict_json(run_info), indent=2, default=_json_default) + "\n",
                      sync=False)


def load_outputs(out_dir):
    """The outputs of :func:`process_file` read back from ``out_dir``: a ``ReductionResult``.

    ``records`` (``records.nc``, loaded into memory), ``stages`` (``stages.csv``), ``qc``
    (``qc.json``) and ``metadata`` (``run.json``). The folder is checked first
    (:func:`check_manifest`, the JSON schemas, the declared size of ``records.nc``): a missing,
    unreadable or foreign file is a :class:`~labkit.errors.RunDataError` naming it.
    """

    from labkit.reduction import ReductionResult

    out = Path(out_dir)
    missing = [f for f in OUTPUT_FILES if not (out / f).is_file()]
    if missing:
        raise RunDataError(f"{out}: not a complete processed run (missing {', '.join(missing)})",
                           expected="a folder written by 'labkit process'")
    _check_folder(out)
    docs = {name: read_run_document(out / name) for name in ("qc.json", "run.json")}
    stages = read_stages(out / "stages.csv")
    check_records_size(out / "records.nc")
    try:
        records = load_netcdf(out / "records.nc")  # under labkit's netCDF lock: no overlap with a write
    except (OSError, ValueError, RuntimeError, KeyError, TypeError, MemoryError) as exc:
        raise RunDataError(f"unreadable netCDF: {str(exc)[:200]}", file=out / "records.nc") from None
    return ReductionResult(records, stages, docs["qc.json"], docs["run.json"])


class RunFolderNote(UserWarning):
    """A run folder read without the checks of its manifest (one written before labkit wrote manifests)."""


def _check_folder(folder: Path):
    """:func:`check_manifest`, and a :class:`RunFolderNote` for a processed folder without a manifest."""
    manifest = check_manifest(folder)
    if manifest is None and (folder / "run.json").is_file():
        import warnings

        from labkit.storage import folder_is_locked

        if folder_is_locked(folder):  # a first write under way: its manifest comes last
            raise RunDataError("the folder is being written by another process", file=folder,
                               expected="wait for it to finish")

        warnings.warn(f"{folder}: no {MANIFEST_NAME} (written by hand or by an earlier labkit): read without "
                      "checking that its files belong together; re-process the log to add one", RunFolderNote, stacklevel=3)
    return manifest


def read_run_document(path):
    """``qc.json`` or ``run.json`` of a run folder, checked against its schema (``run.json``'s
    ``config`` against the run-configuration schema too)."""
    path = Path(path)
    if path.name == "run.json":
        doc = read_json_document(path, "run.schema.json")
        from labkit.config import validate_against_schema
        from labkit.errors import ConfigError

        try:
            validate_against_schema(doc.get("config") or {}, "run_config.schema.json", str(path))
        except ConfigError as exc:
            raise RunDataError(f"its config {exc.message}", file=path) from None
        return doc
    return read_json_document(path, "qc.schema.json" if path.name == "qc.json" else None)


def file_sha256(path) -> str:
    """The sha256 of a file, hex."""
    return sha256_of(path)


def load_processed(path):
    """A processed run: a folder written by ``labkit process`` or a ``stages.csv``.

    Returns ``(stages DataFrame, qc dict or None, run dict or None, inputs [(label, sha256)])``.
    ``qc.json`` and ``run.json`` are looked for beside the stages file and checked against their
    schemas; a folder with a manifest is checked against it first (:func:`check_manifest`).
    """

    p = Path(path)
    stages_path = p / "stages.csv" if p.is_dir() else p
    if not stages_path.exists():
        raise RunDataError(f"{p}: no stages.csv there; expected a folder written by 'labkit process' or a stages.csv")
    if p.is_dir() or stages_path.name == "stages.csv":
        _check_folder(stages_path.parent)
    try:
        stages = read_stages(stages_path)
    except RunDataError:
        if stages_path.name == "stages.csv":
            raise
        raise RunDataError(f"{stages_path}: a raw lab log, not a processed run; process it first: labkit process "
                           f"{stages_path} --config RUN.toml --out RUN_DIR, then validate RUN_DIR") from None
    need = {"closure_stress_psi"}
    measured = {"permeability_D", "width_mm", "conductivity_mDft"}
    if not need <= set(stages.columns) or not (measured & set(stages.columns)):
        raise RunDataError(f"{stages_path}: " + (
            f"a raw lab log, not a processed run; process it first: labkit process {stages_path} "
            "--config RUN.toml --out RUN_DIR, then validate RUN_DIR" if stages_path.name != "stages.csv" else
            "not a stages table"), expected=None if stages_path.name != "stages.csv" else (
                "the columns closure_stress_psi and permeability_D, width_mm or conductivity_mDft (found "
                f"{', '.join(map(str, stages.columns))[:200]})"))
    inputs = [(stages_path.name, file_sha256(stages_path))]
    docs = {}
    for name in ("qc.json", "run.json"):
        f = stages_path.parent / name
        if f.exists():
            docs[name] = read_run_document(f)
            inputs.append((name, file_sha256(f)))
    return stages, docs.get("qc.json"), docs.get("run.json"), inputs


# --- the run folder as one unit: its manifest, its lock, the files an earlier run leaves ---------------

#: the manifest of a run folder: every file labkit wrote there, its sha256, size and writer, and the run's inputs
MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "labkit-run-folder/1"
#: files later commands write into a run folder (validate, report, compare): retired when the run is re-processed
DERIVED_FILES = ("validation.csv", "report.html", "report.pdf", "calibration.json", "compare.csv", "groups.csv",
                 "compare.html", "side_by_side.csv")
#: where re-processing moves the derived files of the earlier run: ``superseded/<UTC time>/``
SUPERSEDED_DIR = "superseded"
#: the largest JSON document of a run folder read [bytes]
MAX_JSON_BYTES = 64 << 20
#: files of a run folder checked to be unchanged, by (path, size, mtime, inode) -> sha256 (a read checks once)
_HASHED: dict = {}


def _file_key(path: Path, tag: str):
    """What identifies the bytes of ``path`` for a check ``tag``: its resolved path, size, mtime and inode."""
    import os

    st = os.stat(path)
    return (tag, str(Path(path).resolve()), st.st_size, st.st_mtime_ns, st.st_ino), st.st_size


def _hash_once(path: Path) -> tuple[str, int]:
    """``(sha256, size)`` of ``path``, hashed again only when its size, mtime or inode changed."""
    key, size = _file_key(path, "sha256")
    sha = _HASHED.get(key)
    if sha is None:
        sha = file_sha256(path)
        _remember(key, sha)
    return sha, size


def _remember(key, value) -> None:
    if len(_HASHED) > 4096:
        _HASHED.clear()
    _HASHED[key] = value


def _json_int(text: str):
    """A JSON integer as an int where it fits 64 bits (18 digits), else as a float (numpy takes both)."""
    return int(text) if len(text.lstrip("-")) <= 18 else _json_float(text)


def _json_float(text: str) -> float:
    """A JSON number as a float; one beyond the float range is refused (it would read as infinite)."""
    value = float(text)
    if not np.isfinite(value):
        raise ValueError(f"the number {text[:40]} is beyond the range of a float")
    return value


def _no_constant(text: str):
    """NaN and Infinity are no JSON (labkit writes a value that is not finite as null)."""
    raise ValueError(f"{text} is not JSON (a value that is not finite is written as null)")


def read_json_document(path, schema_name: str | None = None):
    """A JSON file of a run folder, checked against ``schemas/<schema_name>``.

    Not valid JSON, nested too deeply for the parser, larger than :data:`MAX_JSON_BYTES`, or not
    following the schema: a :class:`~labkit.errors.RunDataError` naming the file and, for the
    schema, the JSON path of the first offending value and what was expected there.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_JSON_BYTES + 1)
    except OSError as exc:
        raise RunDataError(f"unreadable: {exc.strerror or exc}", file=path) from None
    if len(raw) > MAX_JSON_BYTES:
        raise RunDataError(f"larger than {MAX_JSON_BYTES >> 20} MB", file=path,
                           expected=f"a {path.name} as 'labkit process' writes it")
    try:
        doc = json.loads(raw.decode("utf-8"), parse_int=_json_int, parse_float=_json_float,
                         parse_constant=_no_constant)
    except RecursionError:
        raise RunDataError("not valid JSON: nested too deeply", file=path) from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise RunDataError(f"not valid JSON: {str(exc)[:200]}", file=path) from None
    if schema_name:
        key = _file_key(path, schema_name)[0]
        if _HASHED.get(key) is None:  # a file found valid is not checked again while it is unchanged
            check_document(doc, schema_name, path)
            _remember(key, True)
    return doc


def check_document(doc, schema_name: str, path) -> None:
    """``doc`` against ``schemas/<schema_name>``: a RunDataError naming ``path`` and the JSON path otherwise."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(load_schema(schema_name))
    try:
        error = jsonschema.exceptions.best_match(validator.iter_errors(doc))
    except RecursionError:
        raise RunDataError(f"does not follow {schema_name}: nested too deeply", file=path) from None
    if error is None:
        return
    where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in error.absolute_path).lstrip(".")
    message = _short(error.message.replace("\n", " "))
    raise RunDataError(f"does not follow {schema_name} at {where or '(top level)'}: {message}", file=path,
                       expected=f"a {Path(str(path)).name} as 'labkit process' writes it")


def read_manifest(folder):
    """The manifest of ``folder`` (``manifest.json``, schema-checked), or None where it has none."""
    path = Path(folder) / MANIFEST_NAME
    if not path.is_file():
        return None
    return read_json_document(path, "manifest.schema.json")


def check_manifest(folder):
    """Refuse a run folder whose files do not belong together; returns its manifest (None: it has none).

    Every file the manifest lists must be there with the listed size and sha256: a missing file,
    or one whose bytes differ (written by another run, or changed since), is a
    :class:`~labkit.errors.RunDataError` naming it. A file a later command wrote (a validation,
    a report, a comparison) may be deleted: the run's own files still belong together. A folder without a manifest (written by an
    earlier labkit, or by hand) is read as it is; its files are not checked.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is None:
        return None
    busy = "; a writer holds the folder now (wait for it to finish)" if folder_is_locked(folder) else ""
    for name, entry in manifest["files"].items():
        path = folder / name
        derived = entry["written_by"] != "process"
        if not path.is_file() and derived:
            continue  # a validation or report deleted: the run's own files still belong together
        if not path.is_file():
            raise RunDataError(f"listed in {MANIFEST_NAME} (written by 'labkit {entry['written_by']}') but missing"
                               + busy, file=path, expected="the run folder as labkit wrote it; re-process the log")
        sha, size = _hash_once(path)
        if size != entry["size"] or sha != entry["sha256"]:
            raise RunDataError(f"does not belong to this run folder: its {'size' if size != entry['size'] else 'sha256'}"
                               f" differs from the one {MANIFEST_NAME} lists (written by 'labkit "
                               f"{entry['written_by']}'){busy}", file=path,
                               expected="the file as labkit wrote it: delete it and run 'labkit "
                               f"{entry['written_by']}' again" if derived else
                               "files of one run; re-process the log into this folder")
    return manifest


def record_files(folder, names, command: str, inputs: dict | None = None, *, fresh: bool = False) -> dict:
    """Enter ``names`` (files of ``folder``) in its manifest as written by ``command``.

    ``inputs`` (``log``, ``config``) replaces the manifest's inputs; ``fresh`` starts a new
    manifest (``labkit process``). A folder that is no run folder (no ``run.json``) gets none.
    Call it with the folder's :class:`labkit.storage.FolderLock` held. Returns the manifest.
    """
    folder = Path(folder)
    if not fresh and not (folder / "run.json").is_file():
        return {}
    manifest = None if fresh else (read_manifest(folder) if (folder / MANIFEST_NAME).is_file() else None)
    if manifest is None:
        manifest = {"format": MANIFEST_FORMAT, "inputs": {}, "files": {}}
        if not fresh:  # an earlier folder without a manifest: its run's own files enter it as they are
            for name in OUTPUT_FILES:
                if (folder / name).is_file():
                    sha, size = _hash_once(folder / name)
                    manifest["files"][name] = {"sha256": sha, "size": size, "written_by": "process"}
    if inputs is not None:
        manifest["inputs"] = inputs
    for name in names:
        name = Path(name).name
        sha, size = _hash_once(folder / name)
        manifest["files"][name] = {"sha256": sha, "size": size, "written_by": command}
    manifest["files"] = {k: v for k, v in sorted(manifest["files"].items()) if (folder / k).is_file()}
    atomic_write_text(folder / MANIFEST_NAME, json.dumps(manifest, indent=2) + "\n", sync=False)
    return manifest


def retire_derived(folder, reason: str) -> list:
    """Move the derived files of an earlier run (:data:`DERIVED_FILES`) out of ``folder``.

    They go to ``superseded/<UTC time>/`` with a ``NOTE.txt`` saying why (``reason``), so that
    no validation or report of the earlier run stays beside the new run's files. Returns the
    paths they now have.
    """
    import datetime
    import os

    folder = Path(folder)
    old = [folder / name for name in DERIVED_FILES if (folder / name).is_file()]
    if not old:
        return []
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%S.%fZ")
    target = folder / SUPERSEDED_DIR / stamp
    target.mkdir(parents=True, exist_ok=True)
    moved = []
    for path in old:
        os.replace(path, target / path.name)
        moved.append(target / path.name)
    (target / "NOTE.txt").write_text(
        f"Retired {stamp}: {reason}. These files were derived from the earlier run of this folder and do not "
        "describe the files now beside them.\n", encoding="utf-8")
    return moved


def run_inputs(meta, config, log_path=None) -> dict:
    """The manifest's ``inputs`` of a run: the log (name, path where it is a file, sha256) and the
    run configuration (its file's path and sha256 where it came from one, and its hash)."""
    import os

    log = {"name": str(meta.get("source") or Path(str(log_path)).name), "sha256": meta["sha256"]}
    if log_path is not None and os.path.isfile(log_path):
        log["path"] = os.path.abspath(log_path)
    cfg = {"hash": config.hash()}
    source = getattr(config, "source", None)
    if source and os.path.isfile(str(source)):
        cfg.update(path=os.path.abspath(str(source)), sha256=file_sha256(source))
    return {"log": log, "config": cfg}


#: the most a deflate-compressed netCDF variable can expand (zlib's limit is about 1032:1)
MAX_EXPANSION = 1100


def available_memory() -> int | None:
    """Bytes this process can still allocate: the system's available memory, and at most what is left
    under its address-space limit (``RLIMIT_AS``); None where neither can be read."""
    import os
    import resource

    limits = []
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
                    break
    except (OSError, ValueError, IndexError):
        pass
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        try:
            with open("/proc/self/statm") as fh:
                used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            used = 0
        limits.append(max(soft - used, 0))
    return min(limits) if limits else None


def check_records_size(path) -> int:
    """Refuse a ``records.nc`` whose declared dimensions could not be loaded: returns its declared bytes.

    The declared size (every variable's element count times its item size, read from the header
    alone) must fit the file (an uncompressed variable's bytes are in the file; a compressed one
    expands at most :data:`MAX_EXPANSION` times) and twice over in :func:`available_memory`
    (the decoded copy). Else a :class:`~labkit.errors.RunDataError` naming the file.
    """
    path = Path(path)
    try:
        key = _file_key(path, "records size")[0]
    except OSError as exc:
        raise RunDataError(f"unreadable netCDF: {exc.strerror or exc}", file=path) from None
    declared = _HASHED.get(key)
    if declared is None:
        declared = _declared_records_size(path)
        _remember(key, declared)
    free = available_memory()
    if free is not None and 2 * declared > free:
        raise RunDataError(f"declares {declared / 1e9:,.2f} GB of data; {free / 1e9:,.2f} GB of memory is available",
                           file=path, expected="a records.nc that fits in memory twice (load it on a larger machine)")
    return declared


def _declared_records_size(path: Path) -> int:
    """The bytes ``path``'s header declares, refused (RunDataError) beyond what the file can hold."""
    import math
    import os

    import netCDF4

    try:
        file_size = os.path.getsize(path)
        with NETCDF_LOCK, netCDF4.Dataset(path, "r") as nc:
            declared, packed = 0, 0
            for var in nc.variables.values():
                count = math.prod(int(n) for n in var.shape)
                item = var.dtype.itemsize if hasattr(var.dtype, "itemsize") else 1
                size = count * max(int(item), 1)
                declared += size
                filters = var.filters() if nc.data_model == "NETCDF4" else None
                packed += size if not (filters and any(filters.get(k) for k in ("zlib", "szip", "zstd", "bzip2",
                                                                                  "blosc"))) else 0
    except (OSError, ValueError, RuntimeError, KeyError, TypeError, OverflowError) as exc:
        raise RunDataError(f"unreadable netCDF: {str(exc)[:200]}", file=path) from None
    slack = 1 << 20
    if packed > file_size + slack or declared > file_size * MAX_EXPANSION + slack:
        raise RunDataError(f"declares {declared:,} bytes of data in a file of {file_size:,} bytes", file=path,
                           expected="a records.nc as 'labkit process' writes it (re-process the log)")
    return declared


class FolderWriter:
    """Write derived files into a folder as one unit: ``with FolderWriter(...) as w: ...; w.add(path)``.

    Before anything is written, no input (``inputs``: paths) may be one of the files the folder
    would hold (``names``; :func:`labkit.storage.refuse_overwrite`). Then the folder's
    :class:`labkit.storage.FolderLock` is taken (``create``: make the folder; else a missing
    folder is a RunDataError, so that a deleted run folder is never re-created), and with
    ``expect`` (file name -> sha256 read before) a file changed since it was read (the run was
    re-processed meanwhile) is refused. On a clean exit the files added enter the folder's
    manifest as written by ``command`` (where it is a run folder).
    """

    def __init__(self, folder, command: str, *, inputs=(), names=(), create: bool = True, expect=None):
        self.folder, self.command, self.create = Path(folder), command, create
        self.inputs, self.names, self.expect = list(inputs), tuple(names), dict(expect or {})
        self.written: list = []
        self._versions: dict = {}  # path -> its file_version when added (None: no file then)
        self._lock: Any = None  # the FolderLock, held between __enter__ and __exit__

    def __enter__(self):
        refuse_overwrite(self.inputs, [self.folder], self.names)
        if not self.create and not self.folder.is_dir():
            raise RunDataError("the run folder is gone", file=self.folder,
                               expected="an existing run folder (nothing is written into a new one)")
        self._lock = FolderLock(self.folder, command=f"labkit {self.command}")
        self._lock.__enter__()
        try:
            for name, sha in self.expect.items():
                path = self.folder / name  # an absolute path stays itself
                if sha and (not path.is_file() or _hash_once(path)[0] != sha):
                    raise RunDataError("changed while it was being read (the run was re-processed meanwhile)",
                                       file=path, expected=f"run 'labkit {self.command}' again")
        except BaseException:
            self._lock.__exit__(None, None, None)
            raise
        return self

    def add(self, path) -> Path:
        """Note ``path`` (a file of the folder, about to be written) as written; returns it."""
        path = Path(path)
        self.written.append(path)
        self._versions.setdefault(path, file_version(path))
        return path

    def _discard_partial(self) -> None:
        """After a failure: remove the files the block wrote (their version changed since :meth:`add`), so
        that no output of a command that did not finish is left for a later reader; untouched files stay."""
        for path in self.written:
            if file_version(path) != self._versions.get(path):
                with contextlib.suppress(OSError):
                    path.unlink()

    def __exit__(self, kind, value, traceback):
        try:
            if kind is None and self.written:
                record_files(self.folder, [p.name for p in self.written if p.parent == self.folder],
                             self.command)
        except OSError as exc:
            value = exc
        finally:
            try:
                if value is not None:
                    self._discard_partial()
            finally:
                self._lock.__exit__(None, None, None)
        if isinstance(value, OSError) and not isinstance(value, BrokenPipeError):  # a full disk, ...
            raise output_failure(value, self.folder) from None
        return False


def run_files(folder) -> list:
    """The files of a run folder that a later command reads (its outputs and its manifest)."""
    if folder is None:
        return []
    return [Path(folder) / name for name in (*OUTPUT_FILES, MANIFEST_NAME)]


def read_hashes(run) -> dict:
    """``{path: sha256}`` of the run-folder files a :class:`labkit.workflows.runs.RunData` was read from."""
    if getattr(run, "folder", None) is None:
        return {}
    return {Path(run.folder).resolve() / label: sha for label, sha in run.inputs if label in OUTPUT_FILES}
