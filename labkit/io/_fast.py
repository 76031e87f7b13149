"""The concurrency of :mod:`labkit.io`: every thread the reader and the records writer start.

* :class:`Prefetch`: the body of a log read (hashed, decompressed) a few blocks ahead of the
  parser, in a thread;
* :func:`hash_in_background`: the rest of the raw file hashed in a thread while pandas reads the
  file by its path;
* :func:`split_point`, :func:`range_stream`, :func:`read_halves` and :func:`parse_halves`: a large
  plain log parsed in two halves at once;
* :class:`BackgroundNetcdf`: records.nc written in a thread while the run is reduced.

The plain readers and writers (:mod:`~labkit.io.source`, :mod:`~labkit.io.text`,
:mod:`~labkit.io.writers`) start no thread; :func:`labkit.io.read_log` calls into this module.
Threads pay here because the work they overlap releases the GIL: file reads, zlib, sha256, pandas'
C tokeniser and netCDF4's I/O.  Timings are in ``benchmarks/RESULTS.md``.
"""
from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import os
import queue
import threading
from pathlib import Path

import numpy as np

from labkit.errors import IngestError
from labkit.storage import file_digest
from labkit.io.source import BLOCK
from labkit.io.text import Clock, Parts, read_fast
from labkit.io.writers import (
    NETCDF_LOCK, commit_file, is_flat, nc_attribute, netcdf_write_error, put_variable, temporary_name, write_netcdf,
)

__all__ = ["Prefetch", "FileRange", "SPLIT_MIN_BYTES", "hash_in_background", "split_point", "range_stream",
           "read_halves", "parse_halves", "BackgroundNetcdf"]

#: a plain log's body of at least this many bytes (and more rows than :data:`labkit.io.text.ONE_PIECE_ROWS`)
#: is parsed in two halves at once (:func:`split_point`)
SPLIT_MIN_BYTES = 1 << 24


# -- reading ahead ---------------------------------------------------------------------------------

class Prefetch(io.RawIOBase):
    """Reads ``inner`` in a thread, a few blocks ahead of the parser (a gzip log: zlib and sha256
    release the GIL, so decompressing overlaps with parsing on a second core).

    At most ``depth`` blocks wait in the queue (bounded memory); an error in the thread (a
    damaged gzip file, the decompressed-size cap) is raised by the read that reaches it, in order.
    :meth:`stop` ends the thread early (the parser gave up; the Source is closed).
    ``inner`` is read in blocks of :data:`labkit.io.source.BLOCK` bytes.
    """

    def __init__(self, inner, depth=4):
        self._inner, self._queue, self._stopping = inner, queue.Queue(depth), threading.Event()
        self._buf, self._pos, self._done = b"", 0, False
        self._thread = threading.Thread(target=self._produce, name="labkit-prefetch", daemon=True)
        self._thread.start()

    def readable(self):
        return True

    def _put(self, item):
        while not self._stopping.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _produce(self):
        try:
            while not self._stopping.is_set():
                block = self._inner.read(BLOCK)
                if not self._put(block) or not block:
                    return
        except BaseException as exc:  # handed to the reader, in order
            self._put(exc)

    def readinto(self, buf):
        while self._pos >= len(self._buf):
            if self._done:
                return 0
            item = self._queue.get()
            if isinstance(item, BaseException):
                self._done = True
                raise item
            if not item:
                self._done = True
                self._thread.join()
                return 0
            self._buf, self._pos = item, 0
        n = min(len(buf), len(self._buf) - self._pos)
        buf[:n] = self._buf[self._pos:self._pos + n]
        self._pos += n
        return n

    def stop(self):
        self._stopping.set()
        self._thread.join()


class FileRange(io.RawIOBase):
    """Bytes ``start`` to ``stop`` (None: the end) of an open file, by ``pread`` (its own position, so
    several ranges of one descriptor are read at once); notes whether a quote character passed."""

    def __init__(self, fd, start, stop):
        self._fd, self._pos, self._stop = fd, start, stop
        self.quoted, self._cancelled = False, False

    def readable(self):
        return True

    def readinto(self, buf):
        n = len(buf) if self._stop is None else min(len(buf), self._stop - self._pos)
        if n <= 0 or self._cancelled:
            return 0
        data = os.pread(self._fd, n, self._pos)
        if b'"' in data:
            self.quoted = True
        buf[:len(data)] = data
        self._pos += len(data)
        return len(data)

    def cancel(self):
        """Every later read returns nothing (the reader stops early)."""
        self._cancelled = True


def hash_in_background(src) -> threading.Thread:
    """Hash the rest of ``src``'s raw file in a thread (:meth:`labkit.io.source.Source.hash_rest`;
    file reads and sha256 release the GIL).

    Returns the started thread; join it before the Source's ``finish`` or ``close``.
    """
    worker = threading.Thread(target=src.hash_rest, name="labkit-sha256", daemon=True)
    worker.start()
    return worker


# -- a large plain log in two halves -----------------------------------------------------------------

def split_point(src, offset: int) -> int | None:
    """The byte just after the first line break past the middle of the body (which starts at
    ``offset``) of ``src``, a plain file on disk, or None (in memory, gzip, under
    :data:`SPLIT_MIN_BYTES`, or no ``\\n`` within a block of the middle)."""
    fd = src.disk_fd()
    if fd is None:
        return None
    size = os.fstat(fd).st_size
    if size - offset < SPLIT_MIN_BYTES:
        return None
    middle = offset + (size - offset) // 2
    at = os.pread(fd, BLOCK, middle).find(b"\n")
    return middle + at + 1 if 0 <= at and middle + at + 1 < size else None


def range_stream(fd: int, start: int, stop: int | None):
    """A binary stream of the bytes ``start`` to ``stop`` (None: the end) of the open file ``fd``,
    read by ``pread``; its ``.raw`` has ``quoted`` and ``cancel()`` (see :class:`FileRange`)."""
    return io.BufferedReader(FileRange(fd, start, stop), BLOCK)


def read_halves(first, second, head_body, layout, columns, time_kind, label, encoding, capacity):
    """:func:`read_fast` on the two halves of a body at once, the second in a thread (pandas' C
    parser releases the GIL while it tokenises, so the halves are parsed on two cores).

    ``first`` and ``second`` are binary streams of the body's bytes split at a line break;
    ``head_body`` the body's first lines (already read), from which an ISO time column takes
    its first timestamp before the halves start, so both count seconds from the same record.
    Returns what :func:`read_fast` returns for the whole body (line numbers, suspects and
    values in file order), or ``(None, None)`` when either half does not read (the caller then
    parses the whole body again in order, which names the right line).  ``second`` is a
    buffered stream whose ``raw`` has a ``cancel()`` that makes further reads return nothing.
    """
    tcol = next(c for c in columns if c.channel == "time")
    clock = Clock(time_kind, tcol, label)
    if time_kind == "iso":
        try:
            primed, _ = read_fast(io.BytesIO(head_body), layout, columns, time_kind, label, encoding, 1024,
                                  one_piece=True, clock=clock)
        except IngestError:
            return None, None
        if primed is None or clock.iso.first is None:
            return None, None
    second_clock = copy.copy(clock)
    second_clock.iso = copy.copy(clock.iso)
    out: dict = {}
    parts = Parts(columns, time_kind, capacity)
    second_parts = parts.split(parts.cap // 2)  # the second half parsed into the same arrays, from their middle on

    def read_second():
        try:
            out["second"] = read_fast(second, dataclasses.replace(layout, data_start=0), columns, time_kind,
                                      label, encoding, capacity // 2 + 1024, one_piece=False, clock=second_clock,
                                      parts=second_parts)
        except BaseException as exc:  # handed to the caller below
            out["second"] = exc

    worker = threading.Thread(target=read_second, name="labkit-parse", daemon=True)
    worker.start()
    head = head_suspects = None
    try:
        head, head_suspects = read_fast(first, layout, columns, time_kind, label, encoding, capacity,
                                        one_piece=False, clock=clock, parts=parts)
    except IngestError:  # the caller reads the whole body in order, which names the problem
        head = None
    finally:
        if head is None:  # no use reading the second half
            second.raw.cancel()
        worker.join()
    tail = out["second"]
    if isinstance(tail, IngestError) or head is None:
        return None, None
    if isinstance(tail, BaseException):
        raise tail
    rest, rest_suspects = tail
    if rest is None:
        return None, None
    shift = layout.data_start + head.n_lines
    parts.rejoin(second_parts, shift)
    parsed = parts.join(clock.start_time, [])
    parsed.n_lines = head.n_lines + rest.n_lines
    return parsed, head_suspects + [s + shift for s in rest_suspects]


def parse_halves(src, layout, columns, kind, label, offset, middle, enc, rows):
    """The body of ``src`` (a plain file on disk) in two halves at once (:func:`read_halves`), split
    at byte ``middle`` (:func:`split_point`), while a thread hashes the whole file; ``(None, None)``
    when a half does not read or holds a quote character (a quoted field may span the split).
    ``enc`` is the text encoding for pandas, ``rows`` the estimated row count."""
    fd = src.disk_fd()
    first, second = range_stream(fd, offset, middle), range_stream(fd, middle, None)
    hashing = hash_in_background(src)
    try:
        parsed, suspects = read_halves(first, second, src.head[offset:], layout, columns, kind, label, enc, rows)
    finally:
        hashing.join()
    src.check_unchanged()
    if first.raw.quoted or second.raw.quoted:
        return None, None
    return parsed, suspects


# -- records.nc in the background ---------------------------------------------------------------------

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
    """records.nc written while the caller goes on: :meth:`begin` writes the variables the Dataset
    has now in a thread, :meth:`add` queues those it has gained since, and :meth:`finish` adds the
    rest and the attributes and renames the file into place, as :func:`~labkit.io.writers.write_netcdf` would have
    written it (the same variables in the same order).

    The thread holds :data:`~labkit.io.writers.NETCDF_LOCK` from begin to finish, so the caller must not read or
    write netCDF in between (it would wait for a lock that waits for it); when the lock is busy
    (another thread reads or writes netCDF, or the caller holds it) or the Dataset is not flat,
    :meth:`begin` does nothing and :meth:`finish` writes the whole file then.  The arrays handed
    over must not change in place until :meth:`finish`; a variable replaced meanwhile by new
    values is written again, and one renamed, reordered or given other attributes, dimensions or
    type makes :meth:`finish` write the whole file.  Always call :meth:`finish` or :meth:`abort`
    (which removes the temporary file).

    :meth:`begin`, :meth:`add` and :meth:`complete` are what :func:`labkit.reduction.reduce_run`
    calls on its ``records_writer``.  After :meth:`complete` the thread closes the file at once
    (and, with ``digest``, takes its sha256 and size, :attr:`digest`), while the caller goes on;
    :meth:`finish` then commits it when the Dataset and its attributes are still those given.
    """

    def __init__(self, path, compress: bool = False, digest: bool = False):
        self.path, self.compress, self._digest = Path(path), compress, digest
        self._thread, self._error, self._stale = None, None, False
        self._locked, self._owns_lock = threading.Event(), False
        self._sent: dict = {}  # name -> (dims, values, attrs) handed to the thread, in order
        self._completed: dict | None = None  # the attributes handed over by complete()
        #: ``(sha256 hex, size)`` of the committed file when ``digest`` was asked for, else None
        self.digest: tuple[str, int] | None = None

    def begin(self, ds):
        """Begin writing the variables ``ds`` has now (returns self)."""
        if not is_flat(ds):
            return self
        self._made_folder = not self.path.parent.exists()
        self._tmp = temporary_name(self.path, create=False)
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
        return (not self._stale and is_flat(ds) and dict(ds.sizes) == self._sizes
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
        closed = False
        try:
            closed = self._write()
        except BaseException as exc:  # handed to the caller by finish()
            self._error = netcdf_write_error(exc, self.path)
        finally:
            NETCDF_LOCK.release()
        if closed and self._digest:
            try:
                self._tmp_digest = file_digest(self._tmp)
            except OSError as exc:
                self._error = exc

    def _write(self) -> bool:
        """The thread's netCDF work, from the queue; True when the file was closed complete."""
        import netCDF4

        with netCDF4.Dataset(self._tmp, "x", format="NETCDF4") as nc:
            for dim, size in self._sizes.items():
                nc.createDimension(dim, size)
            while True:
                kind, item = self._queue.get()
                if kind == "abort":
                    return False
                if kind == "values":  # replaced since they were queued
                    for name, values in item:
                        nc.variables[name][:] = values
                    continue
                if kind == "attributes":
                    nc.setncatts({k: nc_attribute(val) for k, val in item.items()})
                    return True
                for name, dims, values, var_attrs in item:
                    put_variable(nc, name, dims, values, var_attrs, self.compress)

    def complete(self, ds, attrs):
        """Every variable is in ``ds``: queue those it has gained and the file's attributes ``attrs``;
        the thread closes the file (and takes its digest) meanwhile (returns self)."""
        if self._thread is None or self._completed is not None:
            return self
        replaced = self._replaced(ds) if self._in_order(ds) else None
        if replaced is None:  # finish writes the whole file
            self._stale = True
            return self
        if replaced:
            self._queue.put(("values", replaced))
            for name, values in replaced:
                dims, _, var_attrs = self._sent[name]
                self._sent[name] = (dims, values, var_attrs)
        self.add(ds)
        self._completed = dict(attrs)
        self._queue.put(("attributes", self._completed))
        return self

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
            self._write_whole(ds)
            return
        replaced = self._replaced(ds) if self._in_order(ds) else None
        if self._completed is not None and not (replaced == [] and list(ds.variables) == list(self._sent)
                                                and _same_attrs(dict(ds.attrs), self._completed)):
            replaced = None  # changed after complete(): the file closed meanwhile is not this one
        if replaced is None:  # renamed, reordered or changed: write it whole, as write_netcdf would
            self.abort()
            self._write_whole(ds)
            return
        if self._completed is None:
            if replaced:
                self._queue.put(("values", replaced))
            self.add(ds)
            self._queue.put(("attributes", dict(ds.attrs)))
        self._thread.join()
        self._thread = None
        try:
            if self._error is not None:
                raise self._error
            commit_file(self._tmp, self.path)
        except BaseException:
            Path(self._tmp).unlink(missing_ok=True)
            raise
        self.digest = getattr(self, "_tmp_digest", None)

    def _write_whole(self, ds):
        write_netcdf(ds, self.path, compress=self.compress)
        if self._digest:
            self.digest = file_digest(self.path)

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
