"""The delimited-text parser: pandas' C parser over the byte stream in chunks, and a line-by-line parser.

The fast path hands the body's bytes (with the detected encoding) straight to pandas' C
parser, one chunk of rows at a time, and converts each chunk's time column at once
(vectorised), so memory stays near the size of the numbers.  Whenever a row does not
parse, the line-by-line parser runs on a second pass: it names the first bad line (or,
with ``skip_bad_rows``, skips the bad lines and lists them).
"""
from __future__ import annotations

import contextlib
import io as _io
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from labkit.errors import IngestError
from labkit.io.channels import THOUSANDS
from labkit.io.layout import MISSING_VALUES, split_line
from labkit.io.timefmt import IsoClock, hms_reference, hms_to_seconds

_MISSING = frozenset(MISSING_VALUES)
CHUNK_ROWS = 1 << 20  # rows a chunk when the log is large (~100 MB of text)
#: logs of up to this many rows (estimated) are parsed in one piece: pandas does best so up to a
#: million rows or so, and chunks of a million rows beat one piece beyond (benchmarks/RESULTS.md)
ONE_PIECE_ROWS = 3 << 19


@dataclass
class Parsed:
    """The body, column by column: numbers in the log's units, text as objects, time in seconds."""

    numbers: dict
    texts: dict
    time: np.ndarray
    line_numbers: np.ndarray
    start_time: str | None = None
    skipped: list = field(default_factory=list)
    n_lines: int = 0  # physical lines the fast parser went through (blank ones included)


def _is_text(col, time_kind) -> bool:
    """Columns kept as text by the parser: a non-numeric time column and unmapped columns."""
    return (col.channel == "time" and time_kind != "number") or col.channel is None


class Clock:
    """The time column of successive chunks -> seconds (every value finite), naming a bad line."""

    def __init__(self, kind, tcol, label, reference=False):
        self.kind, self.tcol, self.label, self.reference = kind, tcol, label, reference
        self.iso = IsoClock(label, tcol.header) if kind == "iso" else None
        self.factor = None
        if kind == "number":
            from labkit.units import ureg

            self.factor = ureg.Quantity(1.0, tcol.unit).to("s").magnitude

    def seconds(self, values, line_numbers) -> np.ndarray:
        if self.kind == "hms":
            hms = hms_reference if self.reference else hms_to_seconds
            t = hms(values if not self.reference else list(values), self.label, self.tcol.header, line_numbers)
        elif self.kind == "iso":
            t = self.iso.seconds(values, line_numbers)
        else:
            t = np.asarray(values, dtype=float) * self.factor
        if not np.isfinite(t).all():
            i = int(np.flatnonzero(~np.isfinite(t))[0])
            raise IngestError("missing or infinite time value", file=self.label, line=int(line_numbers[i]),
                              column=self.tcol.header, expected="every record to have a time")
        return t

    @property
    def start_time(self):
        return self.iso.start_time if self.iso else None


def _writeable(a: np.ndarray) -> np.ndarray:
    """``a`` made writeable where its memory is (a read-only view of a writeable array), else a copy."""
    if not a.flags.writeable:
        try:
            a.flags.writeable = True
        except ValueError:
            a = a.copy()
    return a


class Parts:
    """Every column's values, written chunk by chunk into arrays sized from an estimate of the row count.

    The arrays grow (by half) if the estimate was low; an estimate that is too high costs no
    memory, since pages never written are never resident.
    """

    def __init__(self, columns, time_kind, capacity=CHUNK_ROWS):
        self.tcol = next(c for c in columns if c.channel == "time")
        self.numeric = [c.index for c in columns if not _is_text(c, time_kind) and c is not self.tcol]
        self.text = [c.index for c in columns if _is_text(c, time_kind) and c is not self.tcol]
        self.n, self.cap = 0, max(int(capacity), 1)
        self.arrays = {i: np.empty(self.cap) for i in self.numeric}
        self.arrays["time"], self.arrays["lines"] = np.empty(self.cap), np.empty(self.cap, dtype=np.int64)
        self.texts = {i: [] for i in self.text}
        self.tail, self.views = None, False  # see split()

    def _grow(self, need):
        self.cap = max(need, self.cap + self.cap // 2)
        for key, a in self.arrays.items():
            bigger = np.empty(self.cap, dtype=a.dtype)
            bigger[: self.n] = a[: self.n]
            self.arrays[key] = bigger
        self.tail, self.views = None, False  # arrays of its own now

    def split(self, start) -> Parts:
        """Parts that write into these arrays from row ``start`` on (views; another reader may fill them
        at the same time), these keeping the rows before ``start``; :meth:`rejoin` moves the tail's rows
        to follow these.  Either side outgrowing its share gets arrays of its own (then :meth:`rejoin`
        copies)."""
        tail = Parts.__new__(Parts)
        tail.tcol, tail.numeric, tail.text = self.tcol, self.numeric, self.text
        tail.n, tail.cap = 0, max(self.cap - start, 0)
        tail.arrays = {key: a[start:] for key, a in self.arrays.items()}
        tail.texts = {i: [] for i in self.text}
        tail.tail, tail.views = None, True
        self.cap = min(self.cap, start)
        self.tail = (tail, start, {key: a for key, a in self.arrays.items()})
        return tail

    def rejoin(self, tail, line_shift):
        """Append the rows of ``tail`` (from :meth:`split`), their line numbers shifted by ``line_shift``:
        moved within the arrays where both sides kept them, else copied."""
        k = tail.n
        own = self.tail is not None and self.tail[0] is tail and tail.views
        if not own:
            if self.tail is not None:  # these arrays kept: the rows the tail left are free again
                self.cap = len(self.arrays["time"])
            self.tail = None
            self.add(lambda i: tail.arrays[i][:k] if i in tail.arrays else np.concatenate(tail.texts[i])
                     if tail.texts[i] else np.empty(0, dtype=object),
                     tail.arrays["time"][:k], tail.arrays["lines"][:k] + line_shift)
            return
        _, start, whole = self.tail
        n = self.n
        for a in whole.values():  # the same arrays: rows start..start+k moved down to n (a move, overlap-safe)
            a[n:n + k] = a[start:start + k]
        whole["lines"][n:n + k] += line_shift
        self.arrays, self.cap = whole, len(whole["time"])
        for i in self.text:
            self.texts[i].extend(tail.texts[i])
        self.n += k
        self.tail = None

    def take(self, get, t, lines):
        """The one and only piece, without copying: its columns become the arrays.

        The piece's frame is this reader's own and is dropped once its columns are taken, so its
        number columns are taken writeable (pandas hands them out read-only): the conversion to SI
        (:func:`labkit.io.dataset.to_dataset`) then works in place instead of holding a copy of
        every column beside the frame.
        """
        self.n = self.cap = len(lines)
        self.arrays = {i: _writeable(np.asarray(get(i), dtype=float)) for i in self.numeric}
        self.arrays["time"], self.arrays["lines"] = t, lines
        for i in self.text:
            self.texts[i].append(np.asarray(get(i), dtype=object))

    def add(self, get, t, lines):
        k = len(lines)
        if self.n + k > self.cap:
            self._grow(self.n + k)
        sl = slice(self.n, self.n + k)
        for i in self.numeric:
            self.arrays[i][sl] = get(i)
        self.arrays["time"][sl], self.arrays["lines"][sl] = t, lines
        for i in self.text:
            self.texts[i].append(np.asarray(get(i), dtype=object))
        self.n += k

    def join(self, start_time, skipped) -> Parsed:
        a = {key: v[: self.n] for key, v in self.arrays.items()}
        texts = {i: np.concatenate(v) if v else np.empty(0, dtype=object) for i, v in self.texts.items()}
        return Parsed({i: a[i] for i in self.numeric}, texts, a["time"], a["lines"], start_time, skipped)


#: the name of the column :func:`_chunks` adds past the header's (never a header's name: ``c<index>``)
SURPLUS = "surplus"


#: a log file of at least this many bytes may be parsed by pandas' parallel reader (pandas >= 3.1);
#: a smaller one is parsed in one thread. The parallel reader holds its workers' pieces beside the
#: columns it joins them into: on the 90,000-record benchmark log (8.8 MB) that was 18 MiB of a
#: 203 MiB peak for ~0.04 s of wall time; at 900,000 records (88 MB) it halves the read
#: (benchmarks/RESULTS.md)
PARALLEL_MIN_BYTES = 32 << 20


def _parser_input(stream, stack):
    """What pandas reads: ``stream`` itself, or for a file path smaller than :data:`PARALLEL_MIN_BYTES`
    the file opened here (pandas parses an open file in one thread and a path in parallel; the
    bytes and the parser are the same). The file is closed with ``stack``."""
    if not isinstance(stream, str):
        return stream
    try:
        small = os.path.getsize(stream) < PARALLEL_MIN_BYTES
    except OSError:
        return stream  # pandas names the problem
    return stack.enter_context(open(stream, "rb")) if small else stream


def _chunks(stream, layout, columns, time_kind, encoding, one_piece):
    """DataFrames of the body: ``stream`` is a binary stream at the body, or the file's path.

    Given a path (a plain UTF-8 file read in one piece), pandas skips the lines before the
    body itself and may split the file between threads (pandas >= 3.1 reads a local file
    path in parallel, while it parses a stream in one thread); a file smaller than
    :data:`PARALLEL_MIN_BYTES` is parsed in one thread (:func:`_parser_input`).
    """
    import pandas as pd

    names = [f"c{c.index}" for c in columns]
    # the text time column (h:mm:ss, ISO) is left to pandas' inference, which makes it a string
    # column anyway without the per-value conversion an explicit ``str`` costs
    dtypes = {f"c{c.index}": (str if _is_text(c, time_kind) else "float64") for c in columns
              if not (c.channel == "time" and time_kind != "number")}
    # one column more than the header: a row with a field more than the header shows there (a
    # trailing empty field, which moves no value, reads as missing, as does a row of the header's width).
    # Chunks keep it as Python objects, which the parser fills faster than a string column (a pointer a
    # row, freed with the chunk); a file read in one piece keeps the string column, whose missing cells
    # cost a bit a row (benchmarks/RESULTS.md)
    dtypes[SURPLUS] = str if one_piece else object
    skip = layout.data_start if isinstance(stream, str) else None
    with warnings.catch_warnings(), contextlib.ExitStack() as stack:
        warnings.simplefilter("ignore")
        frames = pd.read_csv(
            _parser_input(stream, stack), sep=layout.delimiter, header=None, names=[*names, SURPLUS], dtype=dtypes,
            decimal=layout.decimal, skip_blank_lines=False, engine="c", quotechar='"',
            na_values={**{name: list(MISSING_VALUES) for name in names}, SURPLUS: [""]}, keep_default_na=False,
            index_col=False,
            on_bad_lines="error", encoding=encoding, skiprows=skip, compression=None,
            chunksize=None if one_piece else CHUNK_ROWS,
        )
        yield from ([frames] if one_piece else frames)


def _spans_lines(chunk, text_columns) -> bool:
    """Whether a text cell holds a line break: a quoted field pandas read across lines, where the
    rule is one row a line (a number column with one fails to parse, the time column is checked
    by the clock)."""
    return any(chunk[f"c{i}"].astype(object).str.contains("[\r\n]", regex=True, na=False).any()
               for i in text_columns)


def _blank_rows(chunk, first) -> np.ndarray:
    """Rows with every cell missing (blank lines), checking all columns only where ``first`` is missing."""
    blank = chunk[first].isna().to_numpy()
    if blank.any():
        idx = np.flatnonzero(blank)
        blank[idx] = chunk.iloc[idx].isna().all(axis=1).to_numpy()
    return blank


def read_fast(stream, layout, columns, time_kind, label, encoding, capacity=CHUNK_ROWS, one_piece=None, *,
              clock=None, parts=None):
    """The body through pandas' C parser in chunks, or ``(None, first_suspect_line)`` to diagnose.

    ``stream``: a binary stream positioned at the body, or the path of a plain UTF-8 file
    (see :func:`_chunks`).  ``one_piece``: parse it in one piece (default: when ``capacity``,
    the estimated row count, is at most :data:`ONE_PIECE_ROWS`); a path is always read in one
    piece (by pandas' parallel reader from :data:`PARALLEL_MIN_BYTES` on).

    Returns ``(Parsed, suspects)``: ``suspects`` are lines whose last cell came back missing,
    which may be short rows (the C parser fills them with NaN); the caller checks them.
    ``clock`` (the time column's converter) and ``parts`` (where the values go) default to new ones.
    """
    import pandas as pd

    clock = clock or Clock(time_kind, next(c for c in columns if c.channel == "time"), label)
    parts = parts or Parts(columns, time_kind, capacity)
    suspects, offset = [], 0
    first, last = f"c{columns[0].index}", f"c{columns[-1].index}"
    try:
        one_piece = capacity <= ONE_PIECE_ROWS if one_piece is None else one_piece
        for chunk in _chunks(stream, layout, columns, time_kind, encoding, one_piece):
            if chunk[SURPLUS].notna().any():  # a row with more fields than the header
                return None, None
            if _spans_lines(chunk, parts.text):  # a quote opened a field across line breaks: a row a line
                return None, None
            lines = np.arange(layout.data_start + 1 + offset, layout.data_start + 1 + offset + len(chunk))
            offset += len(chunk)
            blank = _blank_rows(chunk, first)
            suspects.extend(lines[chunk[last].isna().to_numpy() & ~blank].tolist())
            if blank.any():
                chunk, lines = chunk.loc[~blank], lines[~blank]
            try:
                t = clock.seconds(chunk[f"c{parts.tcol.index}"], lines)
            except IngestError:
                if suspects and suspects[0] < int(lines[0]) + len(lines):
                    return None, None  # a short row may come first: let the line-by-line parser order them
                raise
            if one_piece:
                parts.take(lambda i, chunk=chunk: chunk[f"c{i}"].to_numpy(), t, lines)
            else:
                parts.add(lambda i, chunk=chunk: chunk[f"c{i}"], t, lines)
    except IngestError:
        raise
    except UnicodeDecodeError:
        raise
    except (ValueError, pd.errors.ParserError):
        return None, None
    parsed = parts.join(clock.start_time, [])
    parsed.n_lines = offset
    return parsed, suspects


def _row_problem(fields, line_no, layout, columns, numeric_cols, tcol, time_kind, label):
    """The IngestError of one split row, or None when it reads."""
    ncol = len(columns)
    if len(fields) != ncol:
        return IngestError(f"{len(fields)} fields where the header has {ncol}", file=label, line=line_no,
                           expected=f"{ncol} {layout.delimiter_name}-separated fields")
    decimal = layout.decimal
    for c in numeric_cols:
        f = fields[c.index].strip()
        if f in _MISSING:
            continue
        try:
            float(f.replace(",", ".") if decimal == "," else f)
            readable = decimal == "," or "," not in f
        except ValueError:
            readable = False
        if not readable:
            other = "," if decimal == "." else "."
            cause = " (it looks written with a thousands separator)" if THOUSANDS[other].match(f) else ""
            return IngestError(f"not a number{cause}", file=label, line=line_no, column=c.header, found=f,
                               expected=f"a number with {'a decimal comma' if decimal == ',' else 'a decimal point'}"
                                        + (" and no thousands separator" if cause else ""))
    if time_kind == "hms":
        try:
            hms_reference([fields[tcol.index]], label, tcol.header, [line_no])
        except IngestError as exc:
            return exc
    return None


def read_lines(text_stream, layout, columns, time_kind, label, skip_bad_rows) -> Parsed:
    """Row by row in Python: names the first bad line, or skips bad lines and lists them.

    Rows are turned into arrays every :data:`CHUNK_ROWS` lines, so memory stays bounded.
    """
    numeric_cols = [c for c in columns if not _is_text(c, time_kind)]
    numeric = {c.index for c in numeric_cols}
    tcol = next(c for c in columns if c.channel == "time")
    to_float = (lambda f: float(f.replace(",", "."))) if layout.decimal == "," else float
    clock, parts, skipped = Clock(time_kind, tcol, label, reference=True), Parts(columns, time_kind), []
    rows, lines = [], []

    def flush():
        if rows:
            cols = list(zip(*rows))
            lines_arr = np.asarray(lines, dtype=np.int64)
            parts.add(lambda i: cols[i], clock.seconds(np.asarray(cols[tcol.index], dtype=object)
                                                       if time_kind != "number" else cols[tcol.index], lines_arr),
                      lines_arr)
            rows.clear()
            lines.clear()

    for offset, line in enumerate(text_stream):
        line_no = layout.data_start + 1 + offset
        line = line.rstrip("\r\n")
        if not line.strip():
            continue
        fields = split_line(line, layout.delimiter)
        problem = _row_problem(fields, line_no, layout, columns, numeric_cols, tcol, time_kind, label)
        if problem is not None:
            if not skip_bad_rows:
                problem.bad_row = True  # a row that skip_bad_rows would skip
                raise problem
            skipped.append({"line": line_no, "reason": problem.message, "column": problem.column})
            continue
        rows.append([(np.nan if f.strip() in _MISSING else to_float(f.strip())) if i in numeric
                     else f.strip() for i, f in enumerate(fields)])
        lines.append(line_no)
        if len(rows) >= CHUNK_ROWS:
            flush()
    flush()
    return parts.join(clock.start_time, skipped)


def short_rows(text_stream, layout, ncol, wanted) -> int | None:
    """The first of the ``wanted`` line numbers whose row has a field count other than ``ncol``."""
    wanted = set(wanted)
    last = max(wanted)
    for offset, line in enumerate(text_stream):
        line_no = layout.data_start + 1 + offset
        if line_no in wanted and len(split_line(line.rstrip("\r\n"), layout.delimiter)) != ncol:
            return line_no
        if line_no >= last:
            break
    return None


def text_lines(binary_stream, encoding):
    """Lines of a binary stream as text (universal newlines, as pandas splits them)."""
    return _io.TextIOWrapper(binary_stream, encoding=encoding, newline=None)
