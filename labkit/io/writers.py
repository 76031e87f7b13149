"""Writers: atomic file writes, records as netCDF4, CSV with formula-like cells neutralised."""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
import threading
from pathlib import Path

import numpy as np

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


def _temporary(path: Path, create: bool = True) -> str:
    """A new temporary file's name beside ``path`` (the file itself is created unless ``create`` is
    False: then the writer creates it exclusively, e.g. netCDF4's mode ``"x"``).

    A writer must never open the temporary file with truncation: on ext4 (``auto_da_alloc``) a file
    truncated on opening is flushed to disk when closed, which took 0.4-0.5 s for a 1.5 GB records.nc
    (measured, benchmarks/RESULTS.md) against nothing for a file created fresh.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    if not create:
        os.unlink(tmp)
    return tmp


def _commit(tmp: str, path: Path) -> None:
    os.chmod(tmp, _umask_mode())
    os.replace(tmp, path)


def atomic_write_bytes(path, data: bytes, sync: bool = True):
    """Write ``data`` to ``path`` through a temporary file and a rename (umask permissions).

    ``sync`` flushes the data to disk before the rename (fsync); outputs that can be derived again
    (a processed run's files, like records.nc) skip it: a few ms a file.
    """
    path = Path(path)
    tmp = _temporary(path)
    try:
        with open(tmp, "r+b") as fh:  # the new empty file, not truncated again (see _temporary)
            fh.write(data)
            if sync:
                fh.flush()
                os.fsync(fh.fileno())
        _commit(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path, text: str, sync: bool = True):
    """Write ``text`` as UTF-8 through a temporary file and a rename (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"), sync)


def _nc_attr(value):
    if isinstance(value, (dict, list, tuple)) or value is None:
        return json.dumps(value, default=str)
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    return value


def _is_flat(ds) -> bool:
    """True when netCDF4 takes every variable as it is (numbers and text)."""
    return all(v.dtype.kind in "fiuUSO" for v in ds.variables.values())


def _put_variable(nc, name, dims, values, attrs, compress):
    if values.dtype.kind in "fiu":
        v = nc.createVariable(name, values.dtype, dims, zlib=compress, complevel=1, shuffle=compress)
    else:
        v = nc.createVariable(name, str, dims)
        values = values.astype(str).astype(object)
    v.setncatts({k: _nc_attr(val) for k, val in attrs.items()})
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
            _put_variable(nc, name, dims, values, attrs, compress)
        nc.setncatts({k: _nc_attr(val) for k, val in ds.attrs.items()})


def _same_array(a, b) -> bool:
    """True when ``a`` and ``b`` are the same array or views of the same memory alike (dtype, shape, strides)."""
    if a is b:
        return True
    if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
        return False
    return (a.dtype == b.dtype and a.shape == b.shape and a.strides == b.strides
            and a.__array_interface__["data"][0] == b.__array_interface__["data"][0])


def _same_attrs(a, b) -> bool:
    """Equal attribute dicts (array values compared element by element)."""
    if a.keys() != b.keys():
        return False
    for key, x in a.items():
        y = b[key]
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (np.shape(x) == np.shape(y) and np.array_equal(x, y)):
                return False
        elif type(x) is not type(y) or x != y:
            return False
    return True


class BackgroundNetcdf:
    """records.nc written while the caller goes on: :meth:`start` writes the variables the Dataset
    has now in a thread, :meth:`add` queues those it has gained since, and :meth:`finish` adds the
    rest and the attributes and renames the file into place, as :func:`write_netcdf` would have
    written it (the same variables in the same order).

    The thread holds :data:`NETCDF_LOCK` from start to finish, so the caller must not read or
    write netCDF in between (it would wait for a lock that waits for it); when the lock is busy
    (another thread reads or writes netCDF, or the caller holds it) or the Dataset is not flat,
    :meth:`start` does nothing and :meth:`finish` writes the whole file then.  The arrays handed
    over must not change in place until :meth:`finish`; a variable replaced meanwhile by new
    values is written again, and one renamed, reordered or given other attributes, dimensions or
    type makes :meth:`finish` write the whole file.  Always call :meth:`finish` or :meth:`abort`
    (which removes the temporary file).
    """

    def __init__(self, path, compress: bool = False):
        self.path, self.compress = Path(path), compress
        self._thread, self._error, self._stale = None, None, False
        self._locked, self._owns_lock = threading.Event(), False
        self._sent: dict = {}  # name -> (dims, values, attrs) handed to the thread, in order

    def start(self, ds):
        """Begin writing the variables ``ds`` has now (returns self)."""
        import queue

        if not _is_flat(ds):
            return self
        self._made_folder = not self.path.parent.exists()
        self._tmp = _temporary(self.path, create=False)
        self._sizes, self._queue = dict(ds.sizes), queue.Queue()
        self._thread = threading.Thread(target=self._run, name="labkit-records.nc", daemon=True)
        self._thread.start()
        self._locked.wait()
        if not self._owns_lock:  # busy: the whole file is written at finish instead
            self._thread.join()
            self._thread = None
            Path(self._tmp).unlink(missing_ok=True)
            return self
        return self.add(ds)

    def _in_order(self, ds) -> bool:
        return (not self._stale and _is_flat(ds) and dict(ds.sizes) == self._sizes
                and list(ds.variables)[: len(self._sent)] == list(self._sent))

    def add(self, ds):
        """Queue the variables ``ds`` has gained since the last call, in its order (returns self)."""
        if self._thread is None:
            return self
        if not self._in_order(ds):
            self._stale = True  # finish writes the whole file
            return self
        batch = [(name, var.dims, var.values, dict(var.attrs)) for name, var in ds.variables.items()
                 if name not in self._sent]
        for name, dims, values, attrs in batch:
            self._sent[name] = (dims, values, attrs)
        if batch:
            self._queue.put(("variables", batch))
        return self

    def _run(self):
        self._owns_lock = NETCDF_LOCK.acquire(blocking=False)
        self._locked.set()
        if not self._owns_lock:
            return
        try:
            import netCDF4

            with netCDF4.Dataset(self._tmp, "x", format="NETCDF4") as nc:
                for dim, size in self._sizes.items():
                    nc.createDimension(dim, size)
                while True:
                    kind, item = self._queue.get()
                    if kind == "abort":
                        return
                    if kind == "values":  # replaced since they were queued
                        for name, values in item:
                            nc.variables[name][:] = values
                        continue
                    if kind == "attributes":
                        nc.setncatts({k: _nc_attr(val) for k, val in item.items()})
                        return
                    for name, dims, values, var_attrs in item:
                        _put_variable(nc, name, dims, values, var_attrs, self.compress)
        except BaseException as exc:  # handed to the caller by finish()
            self._error = exc
        finally:
            NETCDF_LOCK.release()

    def _replaced(self, ds):
        """``[(name, values)]`` of the queued variables that now hold other values, or None when one
        changed more than its values (attributes, dimensions, type)."""
        out = []
        for name, (dims, values, attrs) in self._sent.items():
            var = ds.variables[name]
            now = var.values
            if var.dims != dims or now.dtype != values.dtype or not _same_attrs(var.attrs, attrs):
                return None
            if not _same_array(now, values):
                out.append((name, now))
        return out

    def finish(self, ds):
        """Write what is left of ``ds`` (new or replaced variables, attributes) and commit the file."""
        if self._thread is None:
            write_netcdf(ds, self.path, compress=self.compress)
            return
        replaced = self._replaced(ds) if self._in_order(ds) else None
        if replaced is None:  # renamed, reordered or changed: write it whole, as write_netcdf would
            self.abort()
            write_netcdf(ds, self.path, compress=self.compress)
            return
        if replaced:
            self._queue.put(("values", replaced))
        self.add(ds)
        self._queue.put(("attributes", dict(ds.attrs)))
        self._thread.join()
        self._thread = None
        try:
            if self._error is not None:
                raise self._error
            _commit(self._tmp, self.path)
        except BaseException:
            Path(self._tmp).unlink(missing_ok=True)
            raise

    def abort(self):
        """Stop and remove the temporary file (the caller failed before :meth:`finish`)."""
        if self._thread is None:
            return
        self._queue.put(("abort", None))
        self._thread.join()
        self._thread = None
        Path(self._tmp).unlink(missing_ok=True)
        if self._made_folder:  # leave no empty output folder behind (one with other files stays)
            with contextlib.suppress(OSError):
                self.path.parent.rmdir()


def _write_xarray_netcdf(ds, tmp, compress):
    """Through xarray, for variables netCDF4 does not take as they are (e.g. booleans)."""
    clean = ds.copy()
    encoding = {}
    if compress:
        for name, var in clean.variables.items():
            if var.dtype.kind in "fiu" and var.ndim >= 1:
                encoding[name] = {"zlib": True, "complevel": 1, "shuffle": True}
    clean.attrs = {k: _nc_attr(v) for k, v in clean.attrs.items()}
    with NETCDF_LOCK:
        clean.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)


def write_netcdf(ds, path, compress: bool = False):
    """Write a Dataset as netCDF4 atomically (temporary file, then rename).

    ``compress`` zlib-compresses numeric variables (level 1, shuffled): the sample
    run's records.nc shrinks from 14.8 to 6.7 MB for ~0.2 s more.  Datasets of
    numeric and text variables are written with netCDF4 directly; others (e.g.
    booleans) through xarray.  Either way xarray reads them back the same.
    """
    path = Path(path)
    flat = _is_flat(ds)
    tmp = _temporary(path, create=not flat)  # xarray's writer truncates the file it opens
    try:
        if flat:
            _write_flat_netcdf(ds, tmp, compress)
        else:
            _write_xarray_netcdf(ds, tmp, compress)
        _commit(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_netcdf(path):
    """A netCDF file as an in-memory xarray Dataset, read under :data:`NETCDF_LOCK` (file closed after)."""
    import xarray as xr

    with NETCDF_LOCK, xr.open_dataset(path, engine="netcdf4", lock=False) as ds:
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
