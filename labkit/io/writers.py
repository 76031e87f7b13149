"""Writers: atomic file writes, records as netCDF4, CSV with formula-like cells neutralised."""
from __future__ import annotations

import json
import os
import tempfile
import threading
from pathlib import Path

import numpy as np

from labkit.errors import StorageError
from labkit.storage import free_space_note

#: Serialises labkit's netCDF/HDF5 access within one process.
#:
#: HDF5 (under netCDF4) is not thread-safe, and netCDF4-python releases the GIL
#: during I/O, so two threads of one process (a Dask worker running several tasks,
#: the dashboard's script threads serving several users) must never be inside the
#: library at once.  xarray guards its own calls with a lock that is private to
#: xarray (``xarray.backends.locks``), which labkit must not import.  labkit keeps
#: its own lock instead, and every netCDF access labkit makes goes through it:
#: :func:`write_netcdf` writes under it, and :func:`load_netcdf` -- which the
#: dashboard uses to read records.nc and model curves -- opens, loads and closes
#: the file under it with xarray's own locking switched off (``lock=False``), so
#: a read in the dashboard and a write in a worker thread can never overlap.
#: Reentrant, so a writer called while a read holds it (same thread) does not deadlock.
NETCDF_LOCK = threading.RLock()


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def temporary_name(path: Path, create: bool = True) -> str:
    """A new temporary file's name beside ``path`` (the file itself is created unless ``create`` is
    False: then the writer creates it exclusively, e.g. netCDF4's mode ``"x"``).

    A writer must never open the temporary file with truncation: on ext4 (``auto_da_alloc``) a file
    truncated on opening is flushed to disk when it is closed (the close waits for the whole file),
    while a file created fresh is not.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    if not create:
        os.unlink(tmp)
    return tmp


def commit_file(tmp: str, path: Path) -> None:
    """Give a finished temporary file the umask's mode and rename it to ``path`` (atomic on one file system)."""
    os.chmod(tmp, _umask_mode())
    os.replace(tmp, path)


def atomic_write_bytes(path, data: bytes, sync: bool = True):
    """Write ``data`` to ``path`` through a temporary file and a rename (umask permissions).

    ``sync`` flushes the data to disk before the rename (fsync); outputs that can be derived again
    (a processed run's files, like records.nc) skip it: a few ms a file.
    """
    path = Path(path)
    tmp = temporary_name(path)
    try:
        with open(tmp, "r+b") as fh:  # the new empty file, not truncated again (see temporary_name)
            fh.write(data)
            if sync:
                fh.flush()
                os.fsync(fh.fileno())
        commit_file(tmp, path)
    except BaseException as exc:
        error = netcdf_write_error(exc, path)
        Path(tmp).unlink(missing_ok=True)
        if error is not exc:
            raise error from None
        raise


def atomic_write_text(path, text: str, sync: bool = True):
    """Write ``text`` as UTF-8 through a temporary file and a rename (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"), sync)


#: below this many free bytes on its file system, a write the netCDF library could not make is put down to
#: the file system being full
LOW_SPACE_BYTES = 64 * 2**20


def netcdf_write_error(exc: BaseException, path) -> BaseException:
    """What to raise for ``exc``, raised while writing the netCDF file ``path``.

    netCDF4 reports a write it could not make (a full file system, a file-size limit) as a bare
    ``RuntimeError("NetCDF: HDF error")``, with no errno: that becomes a
    :class:`~labkit.errors.StorageError` naming ``path`` and the free space of its file system, which
    says "no space left" below :data:`LOW_SPACE_BYTES`.  Anything else is returned as it is.  Call it
    while the partial file is still there (the free space is then the write's).
    """
    if not (isinstance(exc, RuntimeError) and str(exc).startswith("NetCDF")):
        return exc
    path = Path(path)
    try:
        fs = os.statvfs(path.parent)
        full = fs.f_bavail * fs.f_frsize < LOW_SPACE_BYTES
    except OSError:
        full = False
    room = free_space_note(path.parent)
    if full:
        return StorageError(f"not written: no space left ({room})", file=path)
    return StorageError(f"not written: the netCDF library failed ({exc}{'; ' + room if room else ''})", file=path)


def nc_attribute(value):
    """A value as a netCDF attribute: containers and None as JSON text, numbers and text as they are."""
    if isinstance(value, (dict, list, tuple)) or value is None:
        return json.dumps(value, default=str)
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    return value


def is_flat(ds) -> bool:
    """True when netCDF4 takes every variable as it is (numbers and text)."""
    return all(v.dtype.kind in "fiuUSO" for v in ds.variables.values())


def put_variable(nc, name, dims, values, attrs, compress):
    """Create one netCDF variable (numbers, or text as strings) with its attributes and write its values."""
    if values.dtype.kind in "fiu":
        v = nc.createVariable(name, values.dtype, dims, zlib=compress, complevel=1, shuffle=compress)
    else:
        v = nc.createVariable(name, str, dims)
        values = values.astype(str).astype(object)
    v.setncatts({k: nc_attribute(val) for k, val in attrs.items()})
    v[:] = values


def _snapshot(ds, skip=()):
    """``(name, dims, values, attrs)`` of the variables of ``ds`` not in ``skip``, in order."""
    return [(name, var.dims, var.values, dict(var.attrs)) for name, var in ds.variables.items() if name not in skip]


def _write_flat_netcdf(ds, tmp, compress):
    """netCDF4 directly for a Dataset of numeric/text variables (no xarray writer, no dask probing)."""
    import netCDF4

    with NETCDF_LOCK, netCDF4.Dataset(tmp, "x", format="NETCDF4") as nc:
        for dim, size in ds.sizes.items():
            nc.createDimension(dim, size)
        for name, dims, values, attrs in _snapshot(ds):
            put_variable(nc, name, dims, values, attrs, compress)
        nc.setncatts({k: nc_attribute(val) for k, val in ds.attrs.items()})


def _write_xarray_netcdf(ds, tmp, compress):
    """Through xarray, for variables netCDF4 does not take as they are (e.g. booleans)."""
    clean = ds.copy()
    encoding = {}
    if compress:
        for name, var in clean.variables.items():
            if var.dtype.kind in "fiu" and var.ndim >= 1:
                encoding[name] = {"zlib": True, "complevel": 1, "shuffle": True}
    clean.attrs = {k: nc_attribute(v) for k, v in clean.attrs.items()}
    with NETCDF_LOCK:
        clean.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)


def write_netcdf(ds, path, compress: bool = False):
    """Write a Dataset as netCDF4 atomically (temporary file, then rename).

    ``compress`` zlib-compresses numeric variables (level 1, shuffled): a smaller file that
    takes longer to write (benchmarks/RESULTS.md).  Datasets of
    numeric and text variables are written with netCDF4 directly; others (e.g.
    booleans) through xarray.  Either way xarray reads them back the same.
    """
    path = Path(path)
    flat = is_flat(ds)
    tmp = temporary_name(path, create=not flat)  # xarray's writer truncates the file it opens
    try:
        if flat:
            _write_flat_netcdf(ds, tmp, compress)
        else:
            _write_xarray_netcdf(ds, tmp, compress)
        commit_file(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_netcdf(path, decode_times: bool = False):
    """A netCDF file as an in-memory xarray Dataset, read under :data:`NETCDF_LOCK` (file closed after).

    ``decode_times`` turns a CF time (``seconds since <timestamp>``) into datetime64; without it
    ``time`` stays in seconds since the first record, which is what labkit's own steps read.
    """
    import xarray as xr

    with NETCDF_LOCK, xr.open_dataset(path, engine="netcdf4", lock=False, decode_times=decode_times) as ds:
        return ds.load()


_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def neutralise_cell(value):
    """Prefix a text cell that a spreadsheet would run as a formula with a quote.

    >>> neutralise_cell("=1+1"), neutralise_cell("-3.5")
    ("'=1+1", '-3.5')
    """
    if isinstance(value, str) and value.startswith(_FORMULA_START):
        try:
            float(value)
            return value
        except ValueError:
            return "'" + value
    return value


def csv_text(frame, float_format="%.6g") -> str:
    """A DataFrame as CSV text, with formula-like text cells neutralised."""
    safe = frame.copy()
    for col in safe.columns:
        if safe[col].dtype == object or str(safe[col].dtype) in ("str", "string"):
            safe[col] = safe[col].map(neutralise_cell)
    safe.columns = [neutralise_cell(str(c)) for c in safe.columns]
    return safe.to_csv(index=False, float_format=float_format, lineterminator="\n")


def write_csv(frame, path, float_format="%.6g", sync: bool = True):
    """Write a DataFrame as CSV atomically, neutralising formula-like text cells."""
    atomic_write_text(path, csv_text(frame, float_format), sync)
