"""The content-addressed raw store and safe file names."""
import hashlib

import pytest

from labkit.storage import StorageError, raw_path, safe_filename, store_raw


@pytest.mark.parametrize("name, safe", [
    ("../../etc/passwd", "passwd"), ("..\\..\\win.ini", "win.ini"), ("/abs/path/run 1.csv", "run_1.csv"),
    (".hidden", "hidden"), ("", "upload"), ("..", "upload"), ("Δp log (v2).txt", "p_log_v2_.txt"),
])
def test_safe_filename(name, safe):
    assert safe_filename(name) == safe


def test_store_raw_once_read_only_and_inside(tmp_path):
    data = b"time [s]\tT [degC]\n0\t21\n"
    path, sha, new = store_raw(tmp_path, "../../evil.csv", data)
    assert new and sha == hashlib.sha256(data).hexdigest()
    assert path.is_relative_to(tmp_path.resolve()) and path.name == "evil.csv"
    assert path.read_bytes() == data and path.stat().st_mode & 0o222 == 0
    again, sha2, new2 = store_raw(tmp_path, "other-name.csv", data)
    assert not new2 and again == path and sha2 == sha


def test_raw_path_rejects_bad_digest(tmp_path):
    with pytest.raises(StorageError, match="not a sha256"):
        raw_path(tmp_path, "../x", "a.csv")


def _log(path, n=20_000):
    lines = ["time [s]\tQ [ml/min]"] + [f"{i}\t{2 + i % 7 * 0.01:.2f}" for i in range(n)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_digest_begun_before_the_read_is_the_logs_and_is_used_once(tmp_path):
    """labkit process begins the log's sha256 before its imports; the reader takes it (instead of hashing
    the bytes again) when it opens that very file, unchanged."""
    import labkit.storage as storage
    from labkit.io import read_log

    log = _log(tmp_path / "run.tsv")
    storage._EARLY.clear()  # the digests earlier tests of this process began and never read
    assert storage.digest_in_background(log)
    assert len(storage._EARLY) == 1
    _, meta = read_log(log)
    assert meta["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()
    assert storage._EARLY == {}  # taken by the reader
    assert not storage.digest_in_background(tmp_path)  # a folder: nothing begun (the reader names it)


def test_a_log_changed_after_its_early_digest_is_hashed_as_read(tmp_path):
    import labkit.storage as storage
    from labkit.io import read_log

    log = _log(tmp_path / "run.tsv")
    storage.digest_in_background(log)
    with open(log, "a") as fh:  # another size and mtime: another file as far as the digest goes
        fh.write("20000\t2.05\n")
    _, meta = read_log(log)
    assert meta["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()
    storage._EARLY.clear()


def test_an_early_digest_that_failed_is_taken_again_from_the_open_file(tmp_path, monkeypatch):
    import labkit.storage as storage
    from labkit.io import read_log

    log = _log(tmp_path / "run.tsv")
    storage.digest_in_background(log)
    monkeypatch.setattr(storage._EarlyDigest, "result", lambda self: None)  # the file changed while hashed
    _, meta = read_log(log)
    assert meta["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()


def test_a_process_run_that_ends_before_reading_leaves_no_early_digest(tmp_path, cli):
    """``labkit process`` begins the log's digest first; a run refused before the read (here: a bad
    option) drops it, so main() run again in the same process starts clean."""
    import labkit.storage as storage

    log = _log(tmp_path / "run.tsv")
    storage._EARLY.clear()
    done = cli("process", str(log), "--max-decompressed-mb", "0", "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and "--max-decompressed-mb" in done.stderr
    assert storage._EARLY == {}
