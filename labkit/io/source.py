"""Opening a log: regular files only, hashed while read, gzip streamed with a cap, the head read first.

A :class:`Source` never holds the whole file: the parser pulls blocks through a
chain of small readers (file -> sha256 -> gunzip -> size cap -> replay of the head),
so memory is bounded by the parsed numbers, not by the text.
"""
from __future__ import annotations

import gzip
import hashlib
import io
import os
import re
import stat
import zlib
from dataclasses import dataclass
from pathlib import Path

from labkit.errors import IngestError
from labkit.storage import digest_block, early_digest

BLOCK = 1 << 20
HEAD_BLOCK = 1 << 16  # the first read of the head
_LINE_BREAK = re.compile(rb"\r\n|\r|\n")


@dataclass(frozen=True)
class Limits:
    """Caps on what one log may cost (each a clear :class:`IngestError` when exceeded).

    ``max_decompressed_mb``: decompressed size of a ``.gz`` log and the declared size of an
    ``.xlsx`` archive's members (``None``: ``LABKIT_MAX_DECOMPRESSED_MB``, else 2048 MB);
    ``max_gzip_ratio``: decompressed over compressed size of a ``.gz`` log, checked once it has
    expanded past ``ratio_floor_mb`` (real logs compress 5-15 times, a noise-free one about 20
    times; a gzip bomb of repeated bytes about 1,000 times);
    ``max_columns``: columns in the header; ``max_header_bytes``: length of the header line
    (and of the ``#`` preamble before it); ``max_xlsx_cells``: a sheet's declared rows x columns.
    """

    max_decompressed_mb: float | None = None
    max_gzip_ratio: float = 50.0
    ratio_floor_mb: float = 16.0
    max_columns: int = 1000
    max_header_bytes: int = 1 << 20
    max_xlsx_cells: int = 50_000_000

    @property
    def decompressed_bytes(self) -> int:
        mb = self.max_decompressed_mb
        if mb is None:
            text = os.environ.get("LABKIT_MAX_DECOMPRESSED_MB", "").strip()
            try:
                mb = float(text) if text else DEFAULT_MAX_DECOMPRESSED_MB
            except ValueError:
                raise IngestError("LABKIT_MAX_DECOMPRESSED_MB is not a number", found=text,
                                  expected="a size in MB such as 2048") from None
        if not mb > 0:
            raise IngestError("the decompressed-size cap must be positive", found=mb, expected="a size in MB")
        return int(mb * 1e6)


#: default cap on the decompressed size of a .gz log [MB] (a 9-million-record log is ~0.9 GB)
DEFAULT_MAX_DECOMPRESSED_MB = 2048.0


class _Hashing(io.RawIOBase):
    """Reads the raw file, feeding every byte to sha256 on the way."""

    def __init__(self, fh, hashing: bool = True):
        self._fh, self.sha256, self.size = fh, hashlib.sha256() if hashing else None, 0

    def readable(self):
        return True

    def readinto(self, buf):
        n = self._fh.readinto(buf)
        if n:
            if self.sha256 is not None:
                self.sha256.update(memoryview(buf)[:n])
            self.size += n
        return n

    def drain(self):
        """Read (and hash) what the parser left, e.g. a gzip trailer (in blocks that let a hashing
        thread run beside one holding the GIL: :func:`labkit.storage.digest_block`)."""
        try:
            size = os.fstat(self._fh.fileno()).st_size
        except (OSError, io.UnsupportedOperation):  # bytes in memory
            size = 0
        buf = memoryview(bytearray(digest_block(size)))
        while self.readinto(buf):
            continue

    def close(self):
        self._fh.close()
        super().close()


#: the largest expansion deflate can encode (a 258-byte match in about 2 bits: about 1,032 times)
DEFLATE_MAX_RATIO = 1032


def _too_large(label, cap) -> IngestError:
    return IngestError(f"the gzip file expands to more than {cap / 1e6:g} MB", file=label,
                       expected="a smaller log, or a larger --max-decompressed-mb (LABKIT_MAX_DECOMPRESSED_MB)")


def _too_compressed(label, plain, packed, limits) -> IngestError:
    return IngestError(f"the gzip file expands {plain / max(packed, 1):,.0f} times (over "
                       f"{limits.max_gzip_ratio:g} times past {limits.ratio_floor_mb:g} MB): a gzip bomb, not a log",
                       file=label, expected=f"a log compressed at most {limits.max_gzip_ratio:g} times "
                                            "(lab logs compress 5-15 times)")


def check_gzip_trailer(label, packed_size: int, trailer: bytes, limits: Limits) -> None:
    """Refuse a gzip file by its trailer before a byte is decompressed.

    ``trailer`` is the file's last 4 bytes, ISIZE: the size of the (last) member's text modulo
    4 GiB (RFC 1952), a lower bound of the text's size; one beyond what deflate can reach
    (:data:`DEFLATE_MAX_RATIO`) is no real trailer (a cut or damaged file) and is left to the
    decompressor to name.  Refused: ISIZE above the
    decompressed-size cap, or above ``limits.ratio_floor_mb`` at more than
    ``limits.max_gzip_ratio`` times ``packed_size`` (the compressed size).  A text that wraps
    past 4 GiB, or a multi-member file, is caught while it is decompressed (:class:`_Gunzip`).
    """
    if len(trailer) != 4:
        return
    isize = int.from_bytes(trailer, "little")
    if isize > DEFLATE_MAX_RATIO * packed_size:  # no deflate stream expands so far: a damaged or cut file,
        return                                   # which decompressing names
    cap = limits.decompressed_bytes
    if isize > cap:
        raise _too_large(label, cap)
    if isize > limits.ratio_floor_mb * 1e6 and isize > limits.max_gzip_ratio * packed_size:
        raise _too_compressed(label, isize, packed_size, limits)


class _Counting(io.RawIOBase):
    """Counts the bytes read through it from ``inner``."""

    def __init__(self, inner):
        self._inner, self.size = inner, 0

    def readable(self):
        return True

    def readinto(self, buf):
        n = self._inner.readinto(buf)
        self.size += n or 0
        return n


class _Gunzip(io.RawIOBase):
    """Decompresses a gzip stream, refusing more than the cap, an expansion ratio above the limit
    (past its floor) and naming damage as an IngestError.

    ``raw`` is the compressed stream; the ratio is taken over the compressed bytes the
    decompressor has asked for (in blocks of a few kB), not those read ahead of it.
    """

    def __init__(self, raw, limits, label):
        self._packed = _Counting(raw)
        self._gz, self._label, self.size = gzip.GzipFile(fileobj=self._packed, mode="rb"), label, 0
        self._limits, self._cap = limits, limits.decompressed_bytes
        self._floor = limits.ratio_floor_mb * 1e6

    def readable(self):
        return True

    def readinto(self, buf):
        try:
            n = self._gz.readinto(buf)
        except (OSError, EOFError, zlib.error) as exc:
            raise IngestError(f"damaged gzip file: {exc}", file=self._label,
                              expected="a complete gzip-compressed text log") from None
        self.size += n
        if self.size > self._cap:
            raise _too_large(self._label, self._cap)
        if self.size > self._floor and self.size > self._limits.max_gzip_ratio * self._packed.size:
            raise _too_compressed(self._label, self.size, self._packed.size, self._limits)
        return n


class _Replay(io.RawIOBase):
    """Serves ``prefix`` and then the rest of ``inner``."""

    def __init__(self, prefix: bytes, inner):
        self._prefix, self._pos, self._inner = memoryview(prefix), 0, inner

    def readable(self):
        return True

    def readinto(self, buf):
        left = len(self._prefix) - self._pos
        if left > 0:
            n = min(left, len(buf))
            buf[:n] = self._prefix[self._pos:self._pos + n]
            self._pos += n
            return n
        return self._inner.readinto(buf) if self._inner is not None else 0


def _digest_of_fd(fd: int) -> tuple[str, int]:
    """``(sha256, size)`` of the whole file open as ``fd``, read from its start by ``pread``."""
    h, offset = hashlib.sha256(), 0
    step = digest_block(os.fstat(fd).st_size)
    while block := os.pread(fd, step, offset):
        h.update(block)
        offset += len(block)
    return h.hexdigest(), offset


def _open_file(path: Path):
    """A regular file opened for reading (no folder, device, FIFO or socket)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise IngestError("no such file", file=path) from None
    except IsADirectoryError:
        raise IngestError("is a folder, not a log file", file=path) from None
    except OSError as exc:
        raise IngestError(f"cannot read: {exc.strerror}", file=path) from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else "a device or socket"
        raise IngestError(f"is {kind}, not a regular file", file=path, expected="a log file")
    os.set_blocking(fd, True)
    return io.FileIO(fd, "rb", closefd=True)


class Source:
    """The bytes of one log: ``head`` (first complete lines) and :meth:`body_stream` for the rest.

    ``gzip`` tells whether the raw bytes were gzip-compressed; ``sha256`` and ``size`` describe
    the raw bytes and are complete after :meth:`finish`.
    """

    def __init__(self, path: Path, data: bytes | None, label, limits: Limits):
        self.label, self.limits = label, limits
        self._path, self._data = path, data
        raw = io.BytesIO(data) if data is not None else _open_file(path)
        #: the digest a command began before reading (labkit.storage.digest_in_background), if any
        self._early = early_digest(os.fstat(raw.fileno())) if data is None else None
        self._raw = _Hashing(raw, hashing=self._early is None)
        magic = self._peek_raw(2)
        self.gzip = magic == b"\x1f\x8b"
        if self.gzip:
            check_gzip_trailer(label, *self._raw_size_and_tail(), limits)
        self._plain = _Gunzip(self._raw_stream, limits, label) if self.gzip else self._raw_stream
        self.head, self._rest, self._eof = b"", b"", False
        self._read_ahead = None

    def _peek_raw(self, n) -> bytes:
        first = self._raw.read(n) or b""
        self._raw_stream = io.BufferedReader(_Replay(first, self._raw), BLOCK)
        return first

    def read_head(self, max_bytes: int, enough) -> bytes:
        """Read blocks until ``enough(head)`` or the end; ``head`` ends on a line break unless at the end."""
        buf = bytearray(self.head + self._rest)
        size = HEAD_BLOCK  # small first (a head of ~250 lines is a few tens of kB), doubling up to BLOCK
        while not enough(buf) and len(buf) <= max_bytes and not self._eof:
            block = self._plain.read(min(size, max_bytes + 1 - len(buf)) or 1)
            size = min(2 * size, BLOCK)
            if not block:
                self._eof = True
                break
            buf += block
        cut = len(buf)
        if not self._eof:
            last = buf.rfind(b"\n")
            last = last if last >= 0 else buf.rfind(b"\r")
            cut = last + 1 if last >= 0 else 0
        self.head, self._rest = bytes(buf[:cut]), bytes(buf[cut:])
        return self.head

    @property
    def start(self) -> bytes:
        """The first bytes read (even when the head holds no complete line)."""
        return (self.head + self._rest)[:8]

    @property
    def at_end(self) -> bool:
        return self._eof and not self._rest

    def all_bytes(self) -> bytes:
        """Everything (for the small inputs read whole: a workbook, UTF-16 text)."""
        chunks = [self.head, self._rest]
        while block := self._plain.read(BLOCK):
            chunks.append(block)
        self._eof, self._rest = True, b""
        return b"".join(chunks)

    def body_stream(self, offset: int, read_ahead=None):
        """A binary stream from byte ``offset`` of the head to the end of the file.

        ``read_ahead(stream)``, when given, wraps the rest of the file (hashed, decompressed) in a
        reader with a ``stop()`` that :meth:`finish` and :meth:`close` call, e.g.
        :class:`labkit.io._fast.Prefetch`, which reads it in a thread ahead of the parser.
        """
        rest = None
        if not self._eof:
            rest = self._plain
            if read_ahead is not None:
                rest = self._read_ahead = read_ahead(self._plain)
        return io.BufferedReader(_Replay(self.head[offset:] + self._rest, rest), BLOCK)

    def _raw_size_and_tail(self) -> tuple[int, bytes]:
        """The raw size and, for a gzip file, its last 4 bytes (the trailer's ISIZE)."""
        if self._data is not None:
            return len(self._data), self._data[-4:]
        fd = self._raw._fh.fileno()
        raw_size = os.fstat(fd).st_size
        return raw_size, os.pread(fd, 4, max(raw_size - 4, 0)) if self.gzip else b""

    def plain_size(self) -> int | None:
        """The size of the (decompressed) text, or an estimate: a gzip trailer's ISIZE (modulo 4 GiB)."""
        raw_size, tail = self._raw_size_and_tail()
        if not self.gzip:
            return raw_size
        isize = int.from_bytes(tail, "little") if len(tail) == 4 else 0
        return isize if isize >= raw_size else None  # wrapped past 4 GiB, or damaged: unknown

    def parser_path(self, encoding: str) -> str | None:
        """The file's path for a parser that opens it itself, or None when it must read the stream.

        Only a plain (not gzip) UTF-8 file on disk whose head has no quote character
        qualifies (pandas then counts the lines before the body as labkit does), and only
        while the path still names the file opened (same device, inode, size and mtime).
        """
        if self._data is not None or self.gzip or encoding not in ("utf-8", "utf-8-sig") or b'"' in self.head:
            return None
        return str(self._path) if self.same_file() else None

    def check_unchanged(self):
        """Raise :class:`IngestError` unless the path still names the very file opened, unchanged
        (a parser that opened the path itself read the file this Source hashed)."""
        if not self.same_file():
            raise IngestError("the file changed while it was read", file=self.label,
                              expected="a log that is not being written to; copy it first")

    def same_file(self) -> bool:
        """True while the path names the very file this Source opened, unchanged."""
        try:
            now = os.stat(self._path)
        except OSError:
            return False
        then = os.fstat(self._raw._fh.fileno())
        return (now.st_dev, now.st_ino, now.st_size, now.st_mtime_ns) == \
            (then.st_dev, then.st_ino, then.st_size, then.st_mtime_ns)

    def disk_fd(self) -> int | None:
        """The descriptor of the raw file when it is a plain (not gzip) file on disk, else None."""
        if self._data is not None or self.gzip:
            return None
        return self._raw._fh.fileno()

    def hash_rest(self):
        """Read and hash what is left of the raw file, which :meth:`finish` would otherwise do; may
        run in another thread while a parser reads the file by its path
        (:func:`labkit.io._fast.hash_in_background`)."""
        if self._early is None:
            self._raw.drain()

    def reopen(self) -> Source:
        """A fresh Source on the same input (a second pass: the line-by-line parser)."""
        return Source(self._path, self._data, self.label, self.limits)

    def _stop_read_ahead(self):
        if self._read_ahead is not None:
            self._read_ahead.stop()
            self._read_ahead = None

    def finish(self) -> tuple[str, int]:
        """sha256 and size of the raw bytes (reads and hashes what is left), or the digest begun
        before the file was read, where it was of this very file, unchanged."""
        self._stop_read_ahead()
        if self._early is not None:
            digest = self._early.result() or _digest_of_fd(self._raw._fh.fileno())  # None: it changed, or failed
            self.check_unchanged()
            return digest
        self._raw.drain()
        return self._raw.sha256.hexdigest(), self._raw.size

    def close(self):
        self._stop_read_ahead()
        self._raw.close()


def line_starts(head: bytes) -> list[int]:
    """Byte offset of each line of ``head`` (line breaks ``\\r\\n``, ``\\r`` or ``\\n``, as pandas reads them)."""
    return [0] + [m.end() for m in _LINE_BREAK.finditer(head)]


def split_lines(head: bytes) -> list[bytes]:
    """The lines of ``head`` without their line breaks."""
    lines = _LINE_BREAK.split(head)
    if lines and lines[-1] == b"":
        lines.pop()
    return lines
