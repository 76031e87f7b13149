"""A processed run copied from labkit's cache folder into a new data folder instead of processed again
(labkit.workflows.run_cache, through process_upload(cache=True))."""
import json
import shutil
from pathlib import Path

import pytest

from labkit.workflows import run_cache, uploads
from repo_paths import ROOT

LOG, CONFIG = ROOT / "sample_data" / "multirate_holds.tsv", ROOT / "sample_data" / "multirate_holds.toml"


def _upload(root: Path):
    path, _ = uploads.store_upload(LOG.name, LOG.read_bytes(), limit_mb=10, root=root)
    return uploads.process_upload(path, uploads.parse_run_config(CONFIG.read_bytes(), CONFIG.name),
                                  uploads.read_options("", None), root=root, cache=True)


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    """The log processed once into a data folder, with the cache entry that processing kept."""
    base = tmp_path_factory.mktemp("kept")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LABKIT_CACHE_DIR", str(base / "cache"))
        result, out = _upload(base / "a")
    return base / "cache", result, Path(out)


@pytest.fixture
def cache(tmp_path, monkeypatch, kept):
    """A cache folder of this test's own, holding the entry of :func:`kept`."""
    folder = tmp_path / "cache"
    shutil.copytree(kept[0], folder)
    monkeypatch.setenv("LABKIT_CACHE_DIR", str(folder))
    return folder / "runs"


def _no_processing(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("processed again instead of copied from the cache")

    monkeypatch.setattr("labkit.catalog.processing.process_task", refuse)


def test_a_second_data_folder_copies_the_run_and_says_where_from(tmp_path, cache, kept, monkeypatch):
    _, first, out_first = kept
    (entry,) = cache.iterdir()  # kept once processed
    _no_processing(monkeypatch)
    second, out_second = _upload(tmp_path / "b")
    assert (tmp_path / "b").resolve() in Path(out_second).resolve().parents
    for name in ("stages.csv", "qc.json", "run.json", "records.nc"):
        assert (Path(out_second) / name).read_bytes() == (Path(out_first) / name).read_bytes()
    assert second.stages.equals(first.stages) and len(second.stages) == 4  # the sample's four holds
    manifest = json.loads((Path(out_second) / "manifest.json").read_text())
    log = Path(manifest["inputs"]["log"]["path"])  # the stored input of this data folder, not of the first
    assert (tmp_path / "b").resolve() in log.resolve().parents and log.read_bytes() == LOG.read_bytes()
    assert manifest["copied_from"]["folder"] == str(entry)


def test_an_entry_whose_files_changed_is_not_used(tmp_path, cache, monkeypatch):
    (entry,) = cache.iterdir()
    stages = entry / "stages.csv"
    stages.chmod(0o644)
    stages.write_text(stages.read_text().replace("1", "2"))
    calls = []
    from labkit.catalog import processing

    original = processing.process_task
    monkeypatch.setattr(processing, "process_task", lambda *a: calls.append(a) or original(*a))
    result, out = _upload(tmp_path / "b")
    assert len(calls) == 1 and len(result.stages) == 4  # processed, not copied
    assert "copied_from" not in json.loads((Path(out) / "manifest.json").read_text())


def test_the_cache_keeps_one_entry_a_run(tmp_path, cache):
    (first,) = cache.iterdir()
    stale = first.with_name("0" * 32 + first.name[32:])  # the same run under an earlier key
    first.rename(stale)
    _upload(tmp_path / "b")  # no valid entry under the current key: processed, kept, the stale one removed
    assert [p.name for p in cache.iterdir()] == [first.name]


def test_no_cache_folder_processes_as_before(tmp_path, monkeypatch):
    monkeypatch.setenv("LABKIT_CACHE_DIR", "0")
    result, out = _upload(tmp_path / "a")
    assert len(result.stages) == 4 and run_cache.entry_folder({"original_name": "x"}, "k") is None
