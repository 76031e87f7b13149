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
