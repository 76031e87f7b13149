"""The streaming reader: the fast path against the line-by-line parser on the same inputs.

No expected output here was produced by the code under test: each test compares two independent
parsers (pandas' C parser on the byte stream, vectorised h:mm:ss / ISO, vs. Python's ``float``
and one regex match per string), or checks values written by the test itself.
"""
import gzip
import hashlib
from pathlib import Path
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import labkit.io._fast as fast
import labkit.io.reader as reader
import labkit.io.text as text
from labkit.io import IngestError, NETCDF_LOCK, read_log, write_netcdf
from labkit.io.timefmt import hms_reference, hms_to_seconds

SAMPLES = [("table7_lab_export.txt", {}), pytest.param("synthetic_run.tsv.gz", {}, marks=pytest.mark.slow),
           ("table7_other_layout.csv", {"column_map": "column_map_other_layout.json"})]


def assert_same(a, b, rtol=1e-12):
    (da, ma), (db, mb) = a, b
    assert set(da.variables) == set(db.variables)
    for name in da.variables:
        x, y = da[name].values, db[name].values
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=rtol, atol=0, err_msg=name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)
        assert da[name].attrs == db[name].attrs, name
    for key in set(ma) | set(mb):
        if key != "skipped_rows":
            assert ma.get(key) == mb.get(key), key
    assert da.attrs == db.attrs


def semicolon_iso_log(path, n=3000, seed=5):
    """SYNTHETIC: a semicolon/decimal-comma/ISO-time log of n records (seeded), with a few blank lines."""
    rng = np.random.default_rng(seed)
    t0 = np.datetime64("2024-03-01T08:00:00", "ms")
    lines = ["# SYNTHETIC test log", "Timestamp [ISO];Pc [bar];Pp [bar];wf1 [mm];wf2 [mm];Q [ml/min];dp [mbar];T [°C]"]
    for i in range(n):
        stamp = np.datetime_as_string(t0 + np.timedelta64(int(i * 1015), "ms"), unit="ms")
        vals = [160 + rng.normal(), 27.5 + rng.normal(), 4.7 + 0.01 * rng.normal(), 4.69, 2.6, 12.3 + rng.normal(),
                121.1]
        lines.append(stamp + ";" + ";".join(f"{v:.4f}".replace(".", ",") for v in vals))
        if i % 997 == 500:
            lines.append("")
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode("utf-8"))
    return path


@pytest.mark.parametrize("name,kw", SAMPLES)
def test_fast_path_equals_line_by_line_parser_on_the_samples(sample_dir, name, kw):
    kw = {k: sample_dir / v for k, v in kw.items()}
    fast = read_log(sample_dir / name, **kw)
    slow = read_log(sample_dir / name, skip_bad_rows=True, **kw)  # the line-by-line parser
    assert slow[1]["skipped_rows"] == []
    assert_same(fast, slow)


def test_fast_path_equals_line_by_line_parser_semicolon_iso(tmp_path):
    path = semicolon_iso_log(tmp_path / "semi.csv")
    fast, slow = read_log(path), read_log(path, skip_bad_rows=True)
    assert fast[1]["time_format"] == "iso" and fast[1]["decimal"] == "," and fast[1]["row_count"] == 3000
    assert fast[1]["start_time"] == "2024-03-01T08:00:00"
    np.testing.assert_allclose(fast[0]["time"].values[:3], [0.0, 1.015, 2.03], rtol=1e-15)
    assert_same(fast, slow)


def test_many_small_chunks_and_a_low_row_estimate_give_the_same_dataset(sample_dir, tmp_path, monkeypatch):
    whole = read_log(sample_dir / "synthetic_run.tsv.gz")
    semi = read_log(semicolon_iso_log(tmp_path / "semi.csv"))
    monkeypatch.setattr(text, "CHUNK_ROWS", 777)
    monkeypatch.setattr(text, "ONE_PIECE_ROWS", 0)
    monkeypatch.setattr(reader.Source, "parser_path", lambda self, encoding: None)  # the stream, in chunks
    monkeypatch.setattr(reader, "_row_estimate", lambda src, offset: 10)  # forces the arrays to grow
    assert_same(read_log(sample_dir / "synthetic_run.tsv.gz"), whole, rtol=0)
    assert_same(read_log(tmp_path / "semi.csv"), semi, rtol=0)


def test_gzip_and_plain_and_upload_bytes_read_the_same(sample_dir, tmp_path):
    raw = (sample_dir / "synthetic_run.tsv.gz").read_bytes()
    plain = tmp_path / "run.tsv"
    plain.write_bytes(gzip.decompress(raw))
    ds_gz, meta_gz = read_log(sample_dir / "synthetic_run.tsv.gz")
    ds_plain, meta_plain = read_log(plain)
    ds_up, meta_up = read_log("upload.tsv.gz", data=raw)
    assert meta_gz["sha256"] == meta_up["sha256"] == hashlib.sha256(raw).hexdigest()
    assert meta_plain["sha256"] == hashlib.sha256(plain.read_bytes()).hexdigest()
    assert meta_gz["size_bytes"] == len(raw) and meta_plain["size_bytes"] == plain.stat().st_size
    for name in ds_gz.variables:
        np.testing.assert_array_equal(ds_gz[name].values, ds_plain[name].values)
        np.testing.assert_array_equal(ds_gz[name].values, ds_up[name].values)


def _log(rows, header="time [s]\tPc [psi]\tPp [psi]\tRemark"):
    return (header + "\n" + "\n".join(rows) + "\n").encode("utf-8")


def test_short_row_far_beyond_the_head_is_named(write):
    rows = [f"{i}\t{1000 + i}\t400\tok" for i in range(5000)]
    rows[3000] = "3000\t4000\t400"  # one field short: the C parser alone would fill it with NaN
    with pytest.raises(IngestError, match="line 3002: 3 fields where the header has 4"):
        read_log(write("short.tsv", "", raw=_log(rows)))


def test_a_missing_last_cell_is_not_a_short_row(write):
    rows = [f"{i}\t{1000 + i}\t400\t" + ("" if i % 3 else "note") for i in range(2000)]
    ds, meta = read_log(write("empty_last.tsv", "", raw=_log(rows)))
    assert meta["row_count"] == 2000


def test_one_field_more_in_the_first_row_is_an_error_not_a_shift(write):
    # pandas would take the first field of such rows as an index and shift every column
    rows = [f"{i}\t{1000 + i}\t400\tok" + ("\textra" if i % 3 == 0 else "") for i in range(50)]
    with pytest.raises(IngestError, match="line 2: 5 fields where the header has 4"):
        read_log(write("shift.tsv", "", raw=_log(rows)))


def test_unbalanced_quote_in_a_header_cell_is_an_error_naming_the_line(write):
    header = 'time [s]\tPc [psi]\t"Remark\tPp [psi]'
    rows = [f"{i}\t{1000 + i}\tok\t400" for i in range(50)]
    with pytest.raises(IngestError, match=r"line 2: 4 fields where the header has 3"):
        read_log(write("quote.tsv", "", raw=_log(rows, header)))


def test_latin1_byte_after_the_head_reads_the_file_as_latin1(write):
    rows = [f"{i}\t{1000 + i}\t400\tok" for i in range(3000)]
    rows[2500] = "2500\t3500\t400\tJ\xe9r\xf4me"
    raw = _log(rows).replace("J\xe9r\xf4me".encode(), "J\xe9r\xf4me".encode("latin-1"))
    ds, meta = read_log(write("latin.tsv", "", raw=raw))
    assert meta["encoding"] == "latin-1" and meta["row_count"] == 3000
    assert ds["extra_remark"].values[2500] == "J\xe9r\xf4me"


@pytest.mark.parametrize("eol", ["\n", "\r\n", "\r"])
def test_line_endings_give_the_same_records_and_line_numbers(write, eol):
    rows = [f"0:00:{i:02d}\t{1000 + i}\t400" for i in range(60)]
    raw = (eol.join(["# SYNTHETIC", "Elapsed Time [hh:mm:ss]\tPc [psi]\tPp [psi]", *rows[:30], "", *rows[30:]])
           + eol).encode()
    ds, meta = read_log(write("eol.tsv", "", raw=raw))
    assert meta["row_count"] == 60 and meta["header_line"] == 2
    np.testing.assert_array_equal(ds["time"].values, np.arange(60.0))
    assert list(ds["source_line"].values[[0, 29, 30]]) == [3, 32, 34]


hms_parts = st.tuples(st.integers(0, 400), st.integers(0, 59), st.integers(0, 59), st.integers(0, 999),
                      st.sampled_from(["", ".", ","]), st.booleans())


@settings(max_examples=60, deadline=None)
@given(st.lists(hms_parts, min_size=1, max_size=40))
def test_vectorised_hms_equals_the_per_string_reference(parts):
    import pandas as pd

    strings = [f"{h}:{m:02d}:{s:02d}" + (f"{mark}{frac}" if mark else "") + (" " if pad else "")
               for h, m, s, frac, mark, pad in parts]
    lines = np.arange(len(strings)) + 2
    expected = np.array([h * 3600.0 + m * 60.0 + s + (float(f"0.{frac}") if mark else 0.0)
                         for h, m, s, frac, mark, pad in parts])
    fast = hms_to_seconds(pd.Series(strings, dtype="str"), "x", "t", lines)
    np.testing.assert_array_equal(fast, hms_reference(strings, "x", "t", lines))
    np.testing.assert_allclose(fast, expected, rtol=1e-15)


@pytest.mark.parametrize("bad,message", [("0:99:99", "must be below 60"), ("1:00:60", "must be below 60"),
                                         ("12:30", "not an elapsed time"), ("", "missing time value")])
def test_bad_elapsed_times_are_named_by_both_parsers(bad, message):
    import pandas as pd

    values = ["0:00:00", "0:00:10", bad, "0:00:30"]
    for parse in (hms_to_seconds, hms_reference):
        arg = pd.Series(values, dtype="str") if parse is hms_to_seconds else values
        with pytest.raises(IngestError, match=f"line 7, column 't': .*{message}"):
            parse(arg, "x", "t", np.array([5, 6, 7, 8]))


def test_write_netcdf_waits_for_labkits_netcdf_lock(sample_dir, tmp_path):
    ds, _ = read_log(sample_dir / "table7_lab_export.txt")
    done = threading.Event()
    target = tmp_path / "records.nc"

    def write():
        write_netcdf(ds, target)
        done.set()

    with NETCDF_LOCK:  # as a dashboard read (labkit.io.load_netcdf) holds it
        worker = threading.Thread(target=write)
        worker.start()
        assert not done.wait(0.5) and not target.exists()
    worker.join(60)
    assert done.is_set() and target.exists()


strict_parts = st.tuples(st.integers(0, 10**9 - 1), st.integers(0, 59), st.integers(0, 59),
                         st.text("0123456789", max_size=9), st.booleans())


@settings(max_examples=80, deadline=None)
@given(st.lists(strict_parts, min_size=1, max_size=60))
def test_numpy_hms_parser_takes_strict_times_and_equals_the_reference(parts):
    import pandas as pd

    from labkit.io.timefmt import _as_arrow, _hms_strict

    strings = [f"{h}:{m:02d}:{s:02d}" + (f".{frac}" if dot else "") for h, m, s, frac, dot in parts]
    series = pd.Series(strings, dtype="str")
    assert _hms_strict(_as_arrow(series)) is not None  # the numpy path took them all
    lines = np.arange(len(strings)) + 2
    np.testing.assert_array_equal(hms_to_seconds(series, "x", "t", lines), hms_reference(strings, "x", "t", lines))


@pytest.mark.parametrize("odd", ["1:2:03", "1:02:3", "1:02:03,5", " 1:02:03", "1:02:03 ", "1:02", "1:02:03:04",
                                 "1:02:03.4.5", "1:02:0.5", "+1:02:03", "1234567890:00:00", "0:00:00.1234567890"])
def test_numpy_hms_parser_hands_anything_not_strict_to_the_general_parser(odd):
    import pandas as pd

    from labkit.io.timefmt import _as_arrow, _hms_strict

    values = ["0:00:00", odd, "0:00:30"]
    assert _hms_strict(_as_arrow(pd.Series(values, dtype="str"))) is None
    lines = np.array([5, 6, 7])
    try:
        expected = hms_reference(values, "x", "t", lines)
    except IngestError as exc:
        with pytest.raises(IngestError, match="line 6"):
            hms_to_seconds(pd.Series(values, dtype="str"), "x", "t", lines)
        assert "line 6" in str(exc)
    else:
        np.testing.assert_array_equal(hms_to_seconds(pd.Series(values, dtype="str"), "x", "t", lines), expected)


def _big_plain_log(path, n=120_000, seed=3):
    """SYNTHETIC: a plain UTF-8 tab-separated log of n records (~7 MB, above pandas' parallel-read size)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 10
    hms = [f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" for s in t.tolist()]
    body = np.column_stack([160 + rng.normal(size=n), 27.5 + rng.normal(size=n), 4.7 + 0.01 * rng.normal(size=n),
                            4.69 + 0.01 * rng.normal(size=n), np.full(n, 2.6), 12.3 + rng.normal(size=n),
                            121.1 + 0.1 * rng.normal(size=n)])
    lines = ["# SYNTHETIC test log (tests/test_io_fast.py, seeded)",
             "Elapsed Time [hh:mm:ss]\tPc [bar]\tPp [bar]\twf1 [mm]\twf2 [mm]\tQ [ml/min]\tΔp [mbar]\tT [°C]"]
    lines += [h + "\t" + "\t".join(f"{v:.5f}" for v in row) for h, row in zip(hms, body.tolist())]
    lines[5000] = lines[5000].split("\t", 1)[0] + "\t\t" + lines[5000].split("\t", 2)[2]  # a missing cell
    path.write_bytes(("\n".join(lines) + "\n").encode("utf-8"))
    return path


@pytest.mark.slow
def test_a_plain_file_read_by_path_equals_the_stream_and_the_upload(tmp_path):
    path = _big_plain_log(tmp_path / "big.tsv")
    src = reader.Source(path, None, path.name, reader.Limits())
    src.read_head(1 << 20, lambda b: len(b) > 4096)
    assert src.parser_path("utf-8") == str(path)  # this file is read by path (in parallel by pandas >= 3.1)
    src.close()
    by_path = read_log(path)
    by_stream = read_log(path, data=path.read_bytes())  # an upload: always the stream
    assert by_path[1]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert by_path[1]["row_count"] == 120_000
    assert np.isnan(by_path[0]["closure_pressure"].values[4998])  # line 5001 = record 4999
    assert by_path[0]["source_line"].values[4998] == 5001
    assert_same(by_path, by_stream, rtol=0)


def test_a_quote_in_the_head_or_a_gzip_or_latin1_file_is_read_as_a_stream(tmp_path):
    quoted = tmp_path / "q.tsv"
    quoted.write_bytes(b'# operator "A\ntime [s]\tPc [psi]\n0\t1\n10\t2\n')
    plain = tmp_path / "p.tsv"
    plain.write_bytes(b"time [s]\tPc [psi]\n0\t1\n10\t2\n")
    zipped = tmp_path / "p.tsv.gz"
    zipped.write_bytes(gzip.compress(plain.read_bytes()))
    for path, encoding, expected in [(quoted, "utf-8", None), (plain, "utf-8", str(plain)), (plain, "latin-1", None),
                                     (zipped, "utf-8", None)]:
        src = reader.Source(path, None, path.name, reader.Limits())
        src.read_head(1 << 20, lambda b: False)
        assert src.parser_path(encoding) == expected, path
        src.close()
    assert read_log(quoted)[1]["row_count"] == 2


def test_a_file_replaced_after_opening_is_not_read_by_path(tmp_path):
    path = tmp_path / "p.tsv"
    path.write_bytes(b"time [s]\tPc [psi]\n0\t1\n10\t2\n")
    src = reader.Source(path, None, path.name, reader.Limits())
    src.read_head(1 << 20, lambda b: False)
    assert src.same_file()
    other = tmp_path / "other.tsv"
    other.write_bytes(b"time [s]\tPc [psi]\n0\t9\n10\t9\n20\t9\n")
    other.replace(path)  # the name now points at another file
    assert not src.same_file() and src.parser_path("utf-8") is None
    src.close()


def _records(sample_dir):
    ds, _ = read_log(sample_dir / "table7_lab_export.txt")
    ds.attrs["note"] = "before"
    return ds


def test_background_records_write_equals_write_netcdf(sample_dir, tmp_path):
    import xarray as xr

    from labkit.io.dataset import record_variable
    from labkit.io._fast import BackgroundNetcdf

    ds = _records(sample_dir)
    writer = BackgroundNetcdf(tmp_path / "bg" / "records.nc").begin(ds)
    assert writer._thread is not None  # the lock was free: written in the background
    ds["closure_pressure"] = record_variable(ds["closure_pressure"].values * 2, ds["closure_pressure"].attrs)
    ds["qc_flags"] = record_variable(np.arange(ds.sizes["time"], dtype=np.int32), {"long_name": "flags"})
    ds.attrs["note"] = "after"
    writer.finish(ds)
    write_netcdf(ds, tmp_path / "fg" / "records.nc")
    with xr.open_dataset(tmp_path / "bg" / "records.nc") as a, xr.open_dataset(tmp_path / "fg" / "records.nc") as b:
        assert a.identical(b) and list(a.variables) == list(b.variables)
        assert a.attrs["note"] == "after"
    assert sorted(p.name for p in (tmp_path / "bg").iterdir()) == ["records.nc"]  # no temporary file left


def test_records_completed_early_are_closed_and_hashed_in_the_thread(sample_dir, tmp_path):
    """complete() hands over the last variables and the attributes: the thread closes the file and takes
    its sha256 while the caller goes on; finish() commits that file, equal to write_netcdf's."""
    import xarray as xr

    from labkit.io.dataset import record_variable
    from labkit.io._fast import BackgroundNetcdf

    ds = _records(sample_dir)
    writer = BackgroundNetcdf(tmp_path / "bg" / "records.nc", digest=True).begin(ds)
    ds["qc_flags"] = record_variable(np.arange(ds.sizes["time"], dtype=np.int32), {"long_name": "flags"})
    attrs = {**ds.attrs, "note": "final"}
    writer.complete(ds, attrs)
    writer._thread.join(timeout=60)  # closed and hashed without finish()
    assert not writer._thread.is_alive() and writer.digest is None  # committed only by finish()
    ds.attrs = dict(attrs)
    writer.finish(ds)
    path = tmp_path / "bg" / "records.nc"
    assert writer.digest == (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_size)
    write_netcdf(ds, tmp_path / "fg" / "records.nc")
    with xr.open_dataset(path) as a, xr.open_dataset(tmp_path / "fg" / "records.nc") as b:
        assert a.identical(b) and list(a.variables) == list(b.variables)


@pytest.mark.parametrize("change", ["values", "attribute", "variable"])
def test_records_changed_after_complete_are_written_whole(sample_dir, tmp_path, change):
    """A variable replaced, an attribute changed or a variable added after complete(): the file closed
    meanwhile is not the Dataset's any more, so finish() writes it whole (with its digest)."""
    import xarray as xr

    from labkit.io.dataset import record_variable
    from labkit.io._fast import BackgroundNetcdf

    ds = _records(sample_dir)
    writer = BackgroundNetcdf(tmp_path / "records.nc", digest=True).begin(ds)
    writer.complete(ds, dict(ds.attrs))
    if change == "values":
        ds["closure_pressure"] = record_variable(ds["closure_pressure"].values * 2, ds["closure_pressure"].attrs)
    elif change == "attribute":
        ds.attrs["note"] = "changed"
    else:
        ds["extra"] = record_variable(np.zeros(ds.sizes["time"]), {})
    writer.finish(ds)
    path = tmp_path / "records.nc"
    with xr.open_dataset(path) as a:
        assert a.identical(ds)
    assert writer.digest == (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_size)
    assert [p.name for p in tmp_path.iterdir()] == ["records.nc"]  # the early file is gone


def test_process_file_takes_records_nc_digest_from_its_writer(sample_dir, tmp_path, monkeypatch):
    """The manifest's sha256 of records.nc is the writer thread's (taken once, right after the file
    closed), and it is the file's."""
    import json

    import labkit.runfolder.outputs as outputs
    from labkit.runfolder.process import process_file

    hashed = []
    real = outputs.file_sha256
    monkeypatch.setattr(outputs, "file_sha256", lambda path: hashed.append(Path(path).name) or real(path))
    _, out = process_file(sample_dir / "table7_lab_export.txt", config=sample_dir / "table7_run.toml",
                          out_dir=tmp_path / "o")
    entry = json.loads((out / "manifest.json").read_text())["files"]["records.nc"]
    data = (out / "records.nc").read_bytes()
    assert entry == {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data), "written_by": "process"}
    assert "records.nc" not in hashed and "stages.csv" in hashed


def test_background_records_write_falls_back_when_the_caller_holds_the_lock(sample_dir, tmp_path):
    from labkit.io._fast import BackgroundNetcdf

    ds = _records(sample_dir)
    with NETCDF_LOCK:  # e.g. a dashboard thread reading; the writer must not wait for it (or deadlock)
        writer = BackgroundNetcdf(tmp_path / "records.nc").begin(ds)
        assert writer._thread is None
        writer.finish(ds)  # written whole, here (the lock is reentrant)
    assert (tmp_path / "records.nc").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["records.nc"]


def test_background_records_write_abort_leaves_nothing(sample_dir, tmp_path):
    from labkit.io._fast import BackgroundNetcdf

    writer = BackgroundNetcdf(tmp_path / "records.nc").begin(_records(sample_dir))
    writer.abort()
    writer.abort()  # twice is harmless
    assert list(tmp_path.iterdir()) == []
    assert NETCDF_LOCK.acquire(blocking=False)  # released by the thread
    NETCDF_LOCK.release()


def test_a_reduction_error_after_the_records_write_began_leaves_no_file(sample_dir, tmp_path, monkeypatch):
    import labkit.reduction.result as result
    from labkit.errors import ReductionError
    from labkit.runfolder.process import process_file

    def broken(*args, **kwargs):
        raise ReductionError("broken on purpose")

    monkeypatch.setattr(result, "summarise_stages", broken)  # fails after the records writer began
    with pytest.raises(ReductionError, match="broken on purpose"):
        process_file(sample_dir / "table7_lab_export.txt", config=sample_dir / "table7_run.toml", out_dir=tmp_path / "o")
    assert not (tmp_path / "o").exists()  # nothing left behind, not even the folder


def test_a_gzip_log_is_decompressed_ahead_in_a_thread_that_always_ends(sample_dir, tmp_path):
    raw = (sample_dir / "synthetic_run.tsv.gz").read_bytes()
    before = {t.name for t in threading.enumerate()}
    ds, meta = read_log(sample_dir / "synthetic_run.tsv.gz")
    assert meta["sha256"] == hashlib.sha256(raw).hexdigest() and meta["row_count"] > 80_000
    damaged = tmp_path / "cut.tsv.gz"
    damaged.write_bytes(raw[: len(raw) // 2])  # cut in the middle: the error comes from the thread
    with pytest.raises(IngestError, match="damaged gzip file"):
        read_log(damaged)
    with pytest.raises(IngestError, match="expands to more than 1 MB"):
        read_log(sample_dir / "synthetic_run.tsv.gz", max_decompressed_mb=1)
    assert "labkit-prefetch" not in {t.name for t in threading.enumerate()} - before


def test_prefetch_stops_when_the_reader_gives_up(tmp_path):
    import io as _io

    from labkit.io._fast import Prefetch

    inner = _io.BytesIO(b"x" * (40 << 20))  # more than the queue holds: the thread waits on it
    pre = Prefetch(inner, depth=2)
    assert pre.read(10) == b"x" * 10
    pre.stop()  # returns: the thread saw the stop while waiting
    assert not pre._thread.is_alive()


iso_parts = st.tuples(st.integers(1990, 2040), st.integers(1, 12), st.integers(1, 28), st.integers(0, 23),
                      st.integers(0, 59), st.integers(0, 59), st.text("0123456789", max_size=9),
                      st.sampled_from(["T", " "]))


@settings(max_examples=60, deadline=None)
@given(st.lists(iso_parts, min_size=1, max_size=30))
def test_pyarrow_iso_timestamps_equal_pandas(parts):
    import pandas as pd

    from labkit.io.timefmt import IsoClock

    strings = [f"{y:04d}-{mo:02d}-{d:02d}{sep}{h:02d}:{mi:02d}:{s:02d}" + (f".{f}" if f else "")
               for y, mo, d, h, mi, s, f, sep in parts]
    series, lines = pd.Series(strings, dtype="str"), np.arange(len(strings)) + 2
    fast, slow = IsoClock("x", "t"), IsoClock("x", "t")
    assert fast._naive_ns(series) is not None  # pyarrow read them all
    slow._naive_ns = lambda values: None  # pandas' ISO8601 parser
    np.testing.assert_array_equal(fast.seconds(series, lines), slow.seconds(series, lines))
    assert (fast.start_time, fast.tz) == (slow.start_time, slow.tz)


def test_naive_then_zoned_timestamps_in_a_later_chunk_are_mixed_timezones():
    import pandas as pd

    from labkit.io.timefmt import IsoClock

    clock = IsoClock("x", "t")
    clock.seconds(pd.Series(["2024-03-01T08:00:00", "2024-03-01T08:00:10"], dtype="str"), np.array([2, 3]))
    with pytest.raises(IngestError, match="mixed timezones"):
        clock.seconds(pd.Series(["2024-03-01T08:00:20Z"], dtype="str"), np.array([4]))
    zoned = IsoClock("x", "t")
    zoned.seconds(pd.Series(["2024-03-01T08:00:00Z"], dtype="str"), np.array([2]))
    with pytest.raises(IngestError, match="mixed timezones"):
        zoned.seconds(pd.Series(["2024-03-01T08:00:20"], dtype="str"), np.array([3]))


# -- a large plain log parsed in two halves at once ----------------------------------------------------------

@pytest.fixture
def halves(monkeypatch):
    """Small logs take the two-halves path; ``serial(path)`` reads one the old way (in order)."""
    monkeypatch.setattr(text, "ONE_PIECE_ROWS", 10)
    monkeypatch.setattr(fast, "SPLIT_MIN_BYTES", 0)
    calls = []
    real = fast.read_halves

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(fast, "read_halves", counting)

    def serial(path, **kw):
        with monkeypatch.context() as m:
            m.setattr(reader, "split_point", lambda src, offset: None)
            return read_log(path, **kw)

    return serial, calls


def hms_log(path, n=4000, seed=3, edit=None):
    """SYNTHETIC: a tab-separated h:mm:ss log of n records (seeded) with blank lines here and there;
    ``edit(lines)`` may change the data lines (index 0 = the first record) before writing."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        s = i * 7
        rows.append(f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}\t" + "\t".join(
            f"{v:.4f}" for v in (2000 + rng.normal(), 100 + rng.normal(), 6.1 + 0.01 * rng.normal(), 5.9, 2.2, 0.5)))
        if i % 701 == 350:
            rows.append("")
    if edit:
        edit(rows)
    head = ["# SYNTHETIC test log", "Elapsed Time [hh:mm:ss]\tPc [psi]\tPp [psi]\tw1 [mm]\tw2 [mm]\tQ [ml/min]\tdp [psi]"]
    path.write_bytes(("\r\n".join(head + rows) + "\r\n").encode("utf-8"))
    return path


def test_two_halves_equal_the_read_in_order(halves, tmp_path):
    serial, calls = halves
    for log in (hms_log(tmp_path / "hms.tsv"), semicolon_iso_log(tmp_path / "iso.csv", n=4000)):
        split = read_log(log)
        assert calls, "the two-halves path was not taken"
        calls.clear()
        plain = serial(log)
        assert not calls
        assert split[0].identical(plain[0]) and split[1] == plain[1]
        lines = split[0]["source_line"].values
        assert lines[0] == 3 and np.all(np.diff(lines) >= 1) and lines.size == split[1]["row_count"]
    assert "labkit-parse" not in {t.name for t in threading.enumerate()}


def test_two_halves_of_a_log_without_a_last_line_break_and_with_timezones(halves, tmp_path):
    serial, calls = halves
    log = tmp_path / "tz.csv"
    semicolon_iso_log(log, n=3000)
    text_ = log.read_bytes().decode("utf-8").rstrip("\r\n")
    lines = text_.split("\r\n")
    lines = lines[:2] + [ln.replace(";", "+01:00;", 1) if ln else ln for ln in lines[2:]]
    log.write_bytes("\r\n".join(lines).encode("utf-8"))  # no line break after the last record
    split, plain = read_log(log), serial(log)
    assert calls and split[0].identical(plain[0]) and split[1] == plain[1]
    assert split[1]["start_time"].endswith("+01:00") and split[0].sizes["time"] == 3000


def test_a_bad_value_in_the_second_half_is_named_at_its_own_line(halves, tmp_path):
    serial, calls = halves

    def spoil(rows):
        rows[3500] = rows[3500].replace("\t", "\tabc", 1)  # Pc of a record late in the file

    log = hms_log(tmp_path / "bad.tsv", edit=spoil)
    with pytest.raises(IngestError) as split_err:
        read_log(log)
    assert calls
    with pytest.raises(IngestError) as plain_err:
        serial(log)
    assert str(split_err.value) == str(plain_err.value)
    assert split_err.value.line == 3 + 3500  # the first record is on line 3; rows[] holds the blank lines too


def test_a_short_row_or_a_quote_in_the_second_half_reads_as_in_order(halves, tmp_path):
    serial, calls = halves

    def short(rows):
        rows[3000] = rows[3000].rsplit("\t", 1)[0]

    log = hms_log(tmp_path / "short.tsv", edit=short)
    with pytest.raises(IngestError) as split_err:
        read_log(log)
    with pytest.raises(IngestError) as plain_err:
        serial(log)
    assert str(split_err.value) == str(plain_err.value) and "fields" in str(split_err.value)

    log = hms_log(tmp_path / "quote.tsv")
    body = log.read_bytes().split(b"\r\n")
    fields = body[3300].split(b"\t")
    fields[1] = b'"' + fields[1] + b'"'  # a quoted number, which pandas reads as the number
    body[3300] = b"\t".join(fields)
    log.write_bytes(b"\r\n".join(body))
    calls.clear()
    split, plain = read_log(log), serial(log)
    assert calls and split[0].identical(plain[0]) and split[1] == plain[1]


def test_background_records_write_in_steps_equals_write_netcdf(sample_dir, tmp_path):
    """begin with the channels, add the derived variables, finish: the file write_netcdf writes; a
    variable renamed or given other attributes meanwhile makes finish write the file whole."""
    import xarray as xr

    from labkit.io.dataset import record_variable
    from labkit.io._fast import BackgroundNetcdf

    def steps(ds, change):
        writer = BackgroundNetcdf(tmp_path / change / "records.nc").begin(ds)
        assert writer._thread is not None
        ds = ds.rename({"closure_pressure": "closure_pressure"})  # shallow copies of the same arrays
        ds["extra"] = record_variable(np.ones(ds.sizes["time"]), {"units": "1"})
        writer.add(ds)
        if change == "renamed":
            ds = ds.rename({"extra": "extra_renamed"})
        elif change == "attributes":
            ds["extra"].attrs["units"] = "m"
        elif change == "values":
            ds["extra"] = record_variable(np.full(ds.sizes["time"], 2.0), {"units": "1"})
        ds["qc_flags"] = record_variable(np.zeros(ds.sizes["time"], dtype=np.int32), {"long_name": "flags"})
        ds.attrs["note"] = "after"
        writer.finish(ds)
        write_netcdf(ds, tmp_path / change / "fg.nc")
        with xr.open_dataset(tmp_path / change / "records.nc") as a, xr.open_dataset(tmp_path / change / "fg.nc") as b:
            assert a.identical(b) and list(a.variables) == list(b.variables)
        return writer

    for change in ("none", "values", "renamed", "attributes"):
        steps(_records(sample_dir), change)
        assert sorted(p.name for p in (tmp_path / change).iterdir()) == ["fg.nc", "records.nc"]
    assert NETCDF_LOCK.acquire(blocking=False)
    NETCDF_LOCK.release()


class _Col:
    def __init__(self, index, channel):
        self.index, self.channel = index, channel


@pytest.mark.parametrize("capacity, n_first, n_second", [
    (100, 40, 45),  # both halves fit their share: the second is moved down within the same arrays
    (100, 62, 30),  # the first outgrows its share: its own arrays, the second copied after it
    (100, 30, 70),  # the second outgrows its share: copied into the rows it left
    (100, 50, 50),  # exactly the shares
    (10, 0, 7),  # an empty first half
])
def test_parts_split_and_rejoin_equal_one_reader_adding_both(capacity, n_first, n_second):
    columns = [_Col(0, "time"), _Col(1, "closure_pressure"), _Col(2, None)]  # a text column too
    rng = np.random.default_rng(capacity + n_first)
    values = rng.normal(size=n_first + n_second)
    words = np.array([f"w{i}" for i in range(values.size)], dtype=object)
    times = np.arange(values.size, dtype=float)

    def fill(parts, lo, hi, line0):
        for a in range(lo, hi, 8):  # in chunks, as the parser adds them
            b = min(a + 8, hi)
            parts.add(lambda i, a=a, b=b: values[a:b] if i == 1 else words[a:b], times[a:b],
                      np.arange(line0 + a - lo, line0 + b - lo))

    one = text.Parts(columns, "hms", capacity)
    fill(one, 0, n_first + n_second, 3)
    whole = text.Parts(columns, "hms", capacity)
    second = whole.split(whole.cap // 2)
    fill(second, n_first, n_first + n_second, 1)  # the second half numbers its lines from 1
    fill(whole, 0, n_first, 3)
    whole.rejoin(second, 2 + n_first)
    want, got = one.join(None, []), whole.join(None, [])
    np.testing.assert_array_equal(got.numbers[1], want.numbers[1])
    np.testing.assert_array_equal(got.time, want.time)
    np.testing.assert_array_equal(got.line_numbers, want.line_numbers)
    np.testing.assert_array_equal(np.concatenate([got.texts[2]]), want.texts[2])
