"""A run folder is one unit, and no output replaces an input: every case a hostile user tried.

Each bad input must give exit status 2 and one line naming the file (and the line, column or
JSON path where there is one), no traceback, and leave every input byte-identical. The logs are
the bundled sample exports (sample_data/, synthetic or transcribed as their headers say).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cli_runner import run_in_process
from repo_paths import SAMPLE

LOG, CONFIG = SAMPLE / "table7_lab_export.txt", SAMPLE / "table7_run.toml"


def _hashes(*paths):
    out = {}
    for p in paths:
        p = Path(p)
        for f in sorted(p.rglob("*")) if p.is_dir() else [p]:
            if f.is_file():
                out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def _refused(res, *needles):
    """Exit 2, one line on stderr naming every needle, no traceback."""
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("labkit: error:")]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr, res.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def t7_run(tmp_path_factory):
    """The sample export processed once; each test copies it."""
    out = tmp_path_factory.mktemp("t7") / "run"
    run_in_process("process", LOG, "--config", CONFIG, "--out", out, "--quiet", check=True)
    return out


@pytest.fixture
def run(t7_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(t7_run, copy)
    return copy


# --- the manifest -------------------------------------------------------------------------------

def test_the_manifest_lists_every_file_with_its_hash_size_writer_and_the_inputs(run):
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["format"] == "labkit-run-folder/1"
    assert sorted(manifest["files"]) == ["qc.json", "records.nc", "run.json", "stages.csv"]
    for name, entry in manifest["files"].items():
        data = (run / name).read_bytes()
        assert entry == {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data), "written_by": "process"}
    log = manifest["inputs"]["log"]
    assert log["name"] == LOG.name and log["sha256"] == hashlib.sha256(LOG.read_bytes()).hexdigest()
    assert Path(log["path"]) == LOG.resolve()
    assert manifest["inputs"]["config"]["sha256"] == hashlib.sha256(CONFIG.read_bytes()).hexdigest()
    assert manifest["inputs"]["config"]["hash"] == json.loads((run / "run.json").read_text())["config_hash"]

    run_in_process("validate", run, "--against", "analytical", check=True)
    files = json.loads((run / "manifest.json").read_text())["files"]
    assert files["validation.csv"]["written_by"] == files["report.html"]["written_by"] == "validate"
    assert files["stages.csv"]["written_by"] == "process"


def test_the_sample_outputs_are_those_of_a_run_written_without_a_manifest(run):
    """stages.csv, qc.json and run.json are what process_file's writer gives (the manifest is beside them)."""
    from labkit.workflows import process_file

    result, _ = process_file(LOG, config=CONFIG, write=False)
    stages = (run / "stages.csv").read_text().splitlines()
    assert len(stages) == len(result.stages) + 1
    assert json.loads((run / "qc.json").read_text())["counts"] == result.qc["counts"]


# --- a folder whose files do not belong together -------------------------------------------------

@pytest.fixture
def other_stages(tmp_path):
    """The stages.csv of another run (the sample export at another salinity)."""
    out = tmp_path / "other"
    run_in_process("process", LOG, "--config", CONFIG, "--salinity", "6", "--viscosity", "mccain", "--out", out, "--quiet", check=True)
    return out / "stages.csv"


@pytest.mark.parametrize("command", [("validate", "{run}", "--against", "analytical"), ("report", "{run}"),
                                     ("compare", "{run}", "--out", "{tmp}/cmp")])
def test_a_mixed_folder_is_refused_naming_the_file(run, other_stages, tmp_path, command):
    shutil.copy(other_stages, run / "stages.csv")
    before = _hashes(run)
    res = run_in_process(*(c.format(run=run, tmp=tmp_path) for c in command))
    _refused(res, "stages.csv", "does not belong to this run folder", "manifest.json")
    assert _hashes(run) == before
    assert not (tmp_path / "cmp").exists()


def test_a_listed_file_that_is_missing_is_refused(run):
    import labkit
    from labkit.errors import RunDataError

    (run / "qc.json").unlink()
    _refused(run_in_process("validate", run, "--against", "analytical"), "qc.json", "listed in manifest.json",
             "missing")
    with pytest.raises(RunDataError, match="qc.json"):
        labkit.open_run(run)


def test_open_run_and_the_dashboards_read_back_refuse_a_mixed_folder(run, other_stages):
    import labkit
    from labkit.errors import RunDataError
    from labkit.workflows import load_outputs

    shutil.copy(other_stages, run / "stages.csv")
    for read in (labkit.open_run, load_outputs):
        with pytest.raises(RunDataError, match="stages.csv: does not belong"):
            read(run)


def test_a_folder_without_a_manifest_is_read_with_a_note(run):
    import labkit

    (run / "manifest.json").unlink()
    with pytest.warns(UserWarning, match="no manifest.json .* re-process the log to add one"):
        assert len(labkit.open_run(run).stages) == 1


def test_a_tampered_manifest_is_refused_naming_its_json_path(run):
    doc = json.loads((run / "manifest.json").read_text())
    doc["files"]["stages.csv"]["size"] = "big"
    (run / "manifest.json").write_text(json.dumps(doc))
    _refused(run_in_process("report", run), "manifest.json", "files.stages.csv.size")


# --- writers take the folder's lock ------------------------------------------------------------

def test_a_second_writer_of_a_locked_folder_exits_2_saying_so(run, monkeypatch):
    from labkit import storage

    monkeypatch.setattr(storage, "LOCK_WAIT_SECONDS", 0.2)
    before = _hashes(run)
    with storage.FolderLock(run):
        for args in (("process", LOG, "--config", CONFIG, "--out", run, "--quiet"),
                     ("validate", run, "--against", "analytical"), ("report", run)):
            _refused(run_in_process(*args), str(run), "being written by another process")
    assert _hashes(run) == before
    run_in_process("report", run, check=True)  # the lock is gone with its holder


def test_two_concurrent_process_runs_into_one_folder_leave_one_whole_run(tmp_path):
    """Two processes at once: each ends in 0 or 2, never a mixed folder (the process boundary is the point)."""
    from labkit.runfolder.outputs import check_manifest

    out = tmp_path / "run"
    syn, syn_cfg = SAMPLE / "synthetic_run.tsv.gz", SAMPLE / "synthetic_run.toml"
    import subprocess

    procs = [subprocess.Popen([sys.executable, "-m", "labkit", "process", str(log), "--config", str(cfg), "--out",
                               str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for log, cfg in ((syn, syn_cfg), (LOG, CONFIG))]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    assert all(rc in (0, 2) for rc, _ in results), results
    assert all("Traceback" not in err for _, err in results)
    manifest = check_manifest(out)  # raises for files of two runs
    run_json = json.loads((out / "run.json").read_text())
    assert manifest["inputs"]["log"]["sha256"] == run_json["sha256"]


def test_a_killed_writers_temporaries_are_removed_by_the_next_write(run):
    (run / ".records.nc.k3q9z1.tmp").write_bytes(b"half a netCDF file")
    (run / ".stages.csv.a1b2c3.tmp").write_bytes(b"stage,kind\n")
    keep = run / "notes.txt"
    keep.write_text("the operator's own notes")
    run_in_process("process", LOG, "--config", CONFIG, "--out", run, "--quiet", check=True)
    assert not list(run.glob(".*.tmp"))
    assert keep.read_text() == "the operator's own notes"


def test_a_killed_process_leaves_no_lock_and_its_temporary_goes_with_the_next_write(tmp_path):
    """kill -9 while records.nc is being written; the next run is not blocked and cleans up."""
    import signal
    import subprocess

    out = tmp_path / "run"
    out.mkdir()
    code = textwrap.dedent(f"""
        import os, time
        from labkit.storage import FolderLock
        with FolderLock({str(out)!r}):
            open(os.path.join({str(out)!r}, ".records.nc.dead01.tmp"), "wb").write(b"partial")
            print("locked", flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    t0 = time.monotonic()
    run_in_process("process", LOG, "--config", CONFIG, "--out", out, "--quiet", check=True)
    assert time.monotonic() - t0 < 20
    assert not list(out.glob(".*.tmp"))


# --- re-processing retires the derived files ---------------------------------------------------

def test_reprocessing_retires_the_earlier_validation_and_report(run):
    run_in_process("validate", run, "--against", "analytical", check=True)
    old_validation = (run / "validation.csv").read_bytes()
    res = run_in_process("process", LOG, "--config", CONFIG, "--salinity", "6", "--viscosity", "mccain", "--out", run, "--quiet")
    assert res.returncode == 0, res.stderr
    assert "moved the earlier run's validation.csv, report.html" in res.stderr
    assert not (run / "validation.csv").exists() and not (run / "report.html").exists()
    (retired,) = (run / "superseded").iterdir()
    assert (retired / "validation.csv").read_bytes() == old_validation
    assert "re-processed" in (retired / "NOTE.txt").read_text()
    files = json.loads((run / "manifest.json").read_text())["files"]
    assert sorted(files) == ["qc.json", "records.nc", "run.json", "stages.csv"]
    run_in_process("validate", run, "--against", "analytical", check=True)  # the new run validates cleanly


# --- report -------------------------------------------------------------------------------------

def test_report_keeps_the_validation_report_and_refuses_to_replace_it(run):
    run_in_process("validate", run, "--against", "analytical", check=True)
    html = (run / "report.html").read_bytes()
    res = run_in_process("report", run)
    assert res.returncode == 0 and "holds the validation" in res.stdout, res.stderr
    assert (run / "report.html").read_bytes() == html
    _refused(run_in_process("report", run, "--against", "thesis-lab"), "report.html", "validation")
    assert (run / "report.html").read_bytes() == html


def test_report_of_a_missing_run_folder_exits_2_and_creates_nothing(tmp_path):
    gone = tmp_path / "gone"
    _refused(run_in_process("report", gone, "--pdf"), str(gone))
    assert not gone.exists()


def test_report_never_recreates_a_run_folder_that_went_away(run):
    """The folder is read, then removed before the write: the write is refused, not a new folder."""
    from labkit.errors import RunDataError
    from labkit.workflows import load_run, report

    data = load_run(run)
    shutil.rmtree(run)
    with pytest.raises(RunDataError, match="gone"):
        report(data)
    assert not run.exists()


# --- --out never replaces an input --------------------------------------------------------------

def test_process_into_the_folder_of_its_input_is_refused(run):
    before = _hashes(run)
    _refused(run_in_process("process", run / "stages.csv", "--out", run), "stages.csv", "is the input")
    assert _hashes(run) == before


def test_process_with_a_hard_link_of_the_log_in_the_out_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    log = tmp_path / "log.txt"
    shutil.copy(LOG, log)
    os.link(log, out / "qc.json")
    before = _hashes(log)
    _refused(run_in_process("process", log, "--config", CONFIG, "--out", out), "qc.json", "log.txt")
    assert _hashes(log) == before


@pytest.mark.parametrize("command,source", [
    (("simulation", "permeability", "{p}", "--box", "{box}", "--method", "kozeny-carman", "--out", "{p}"),
     "synthetic_dem_particles.csv"),
    (("simulation", "import", "{p}", "--out", "{p}"), "synthetic_cfd_table.csv"),
    (("simulation", "import", "{p}", "--kind", "dem", "--box", "{box}", "--out", "{box}"),
     "synthetic_dem_particles.csv"),
])
def test_a_simulation_output_that_is_its_input_is_refused(tmp_path, command, source):
    p, box = tmp_path / "p.csv", tmp_path / "box.csv"
    shutil.copy(SAMPLE / source, p)
    shutil.copy(SAMPLE / "synthetic_dem_box.csv", box)
    before = _hashes(p, box)
    _refused(run_in_process(*(c.format(p=p, box=box) for c in command)), "is the input")
    assert _hashes(p, box) == before


def test_a_symbolic_link_to_the_input_as_output_is_refused(tmp_path):
    p = tmp_path / "cfd.csv"
    shutil.copy(SAMPLE / "synthetic_cfd_table.csv", p)
    (tmp_path / "link.csv").symlink_to(p)
    before = _hashes(p)
    _refused(run_in_process("simulation", "import", p, "--out", tmp_path / "link.csv"), "link.csv", "cfd.csv")
    assert _hashes(p) == before


def test_validate_and_compare_never_write_over_a_model_file(run, tmp_path):
    curve = SAMPLE.parent / "labkit" / "data" / "thesis_measured_api19d_maxprop1630.csv"
    out = tmp_path / "out"
    out.mkdir()
    for name, command in (("validation.csv", ("validate", run, "--against", out / "validation.csv", "--out", out)),
                          ("compare.csv", ("compare", run, "--against", out / "compare.csv", "--out", out))):
        shutil.copy(curve, out / name)
        before = _hashes(out / name)
        _refused(run_in_process(*command), name, "is the input")
        assert _hashes(out / name) == before


def test_catalog_export_over_the_catalog_is_refused(tmp_path):
    data = tmp_path / "data"
    run_in_process("catalog", "add", LOG, "--data", data, check=True)
    db = data / "catalog.sqlite"
    before = _hashes(db)
    _refused(run_in_process("catalog", "export", "--data", data, "--out", db), "catalog.sqlite", "is the input")
    assert _hashes(db) == before


# --- an output that cannot be written ------------------------------------------------------------

SYNTHETIC = SAMPLE / "synthetic_run.tsv.gz"  # its records.nc is ~15 MB


@pytest.fixture
def small_file_system(tmp_path):
    """A 1 MB tmpfs at ``tmp_path / "small"``, unmounted after; skipped where mounting is not allowed
    (not root, or a container without the privilege)."""
    where = tmp_path / "small"
    where.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount command here")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(where)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {done.stderr.strip()[:120]}")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False)


def test_a_full_file_system_is_one_line_and_leaves_no_folder(small_file_system):
    before = _hashes(SYNTHETIC)
    out = small_file_system / "run"
    res = run_in_process("process", SYNTHETIC, "--out", out)
    _refused(res, str(out / "records.nc"), "not written: no space left", "MB free on its file system")
    assert not out.exists() and list(small_file_system.iterdir()) == []
    assert _hashes(SYNTHETIC) == before


def test_a_log_the_raw_store_has_no_room_for_is_one_line_and_leaves_nothing(small_file_system):
    res = run_in_process("catalog", "--data", small_file_system / "data", "add", SYNTHETIC)
    _refused(res, "synthetic_run.tsv.gz: not stored: No space left on device", "MB free on its file system")
    assert list((small_file_system / "data" / "raw").iterdir()) == []  # no temporary, no empty folder


def _file_size_limit(n_bytes):
    """What the child runs first: files of at most ``n_bytes``, a longer write failing (EFBIG) rather than
    killing it."""
    def limit():
        import resource
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, n_bytes))
    return limit


#: the tests that limit a child's file size
LINUX_LIMITS = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE and SIGXFSZ as Linux has them")


@LINUX_LIMITS
def test_a_write_that_fails_is_one_line_and_leaves_nothing(tmp_path):
    """Under a file-size limit: netCDF4 says only "NetCDF: HDF error" of the records.nc it could not write, and
    the line names the file and the free space; the raw store's copy of a log fails the same way."""
    from cli_runner import run_subprocess

    out = tmp_path / "run"
    res = run_subprocess("process", SYNTHETIC, "--out", out, preexec_fn=_file_size_limit(2_000_000), timeout=300)
    _refused(res, str(out / "records.nc"), "not written: the netCDF library failed (NetCDF: HDF error",
             "MB free on its file system")
    assert not out.exists()
    data = tmp_path / "data"
    res = run_subprocess("catalog", "--data", data, "add", SYNTHETIC, preexec_fn=_file_size_limit(1_000_000),
                         timeout=300)  # the log is 1.8 MB
    _refused(res, "synthetic_run.tsv.gz: not stored: File too large")
    assert list((data / "raw").iterdir()) == []


@LINUX_LIMITS
def test_a_validation_that_cannot_be_written_is_one_line_and_leaves_the_folder_as_it_was(run):
    from cli_runner import run_subprocess

    before = _hashes(run)
    res = run_subprocess("validate", run, "--against", "analytical", preexec_fn=_file_size_limit(100_000),
                         timeout=300)  # validation.csv is under 1 kB, report.html over 1 MB
    _refused(res, f"{run}: cannot write the outputs: File too large", "MB free on its file system")
    assert _hashes(run) == before  # the validation.csv it wrote before report.html failed is removed again


def test_only_the_netcdf_librarys_own_errors_are_put_down_to_the_write(tmp_path):
    from labkit.errors import StorageError
    from labkit.io.writers import netcdf_write_error

    for exc in (KeyError("x"), RuntimeError("a bug of ours"), OSError(28, "No space left on device")):
        assert netcdf_write_error(exc, tmp_path / "records.nc") is exc
    error = netcdf_write_error(RuntimeError("NetCDF: HDF error"), tmp_path / "records.nc")
    assert isinstance(error, StorageError) and error.file == tmp_path / "records.nc"


# --- qc.json, run.json, stages.csv, records.nc as a hostile user writes them ---------------------

QC_CASES = {
    "a text for the checks": (lambda doc: doc.update(checks="all"), "at checks"),
    "a budget that is a number": (lambda doc: doc["uncertainty"]["stages"][0]["permeability"].update(budget=5),
                                  "at uncertainty.stages[0].permeability.budget"),
    "a missing value": (lambda doc: doc["uncertainty"]["stages"][0]["width"].pop("value"),
                        "at uncertainty.stages[0].width"),
    "not JSON": ("{not json", "not valid JSON"),
    "deeply nested": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "a number": ("5", "(top level)"),
    "NaN": ('{"standard": NaN}', "NaN is not JSON"),
    "a number beyond a float": ('{"standard": 1' + "0" * 400 + "}", "beyond the range of a float"),
}


@pytest.mark.parametrize("case", sorted(QC_CASES))
@pytest.mark.parametrize("command", ["validate", "report", "compare"])
def test_a_tampered_qc_json_is_refused_naming_the_file_and_path(run, tmp_path, case, command):
    text, where = QC_CASES[case]
    if callable(text):  # the run's own qc.json with one value changed
        doc = json.loads((run / "qc.json").read_text())
        text(doc)
        text = json.dumps(doc)
    (run / "qc.json").write_text(text)
    (run / "manifest.json").unlink()  # an old folder: the schema is what refuses it
    args = {"validate": ("validate", run, "--against", "analytical"), "report": ("report", run),
            "compare": ("compare", run, "--out", tmp_path / "cmp")}[command]
    before = _hashes(run)
    _refused(run_in_process(*args, timeout=30), "qc.json", where)
    assert _hashes(run) == before


RUN_CASES = {
    "a section that is a number": ({"config": {"proppant": 5}}, "run.json", "proppant"),
    "a source that is a list": ({"source": ["a"]}, "run.json", "at source"),
    "a bad log hash": ({"sha256": "zz"}, "run.json", "at sha256"),
}


@pytest.mark.parametrize("case", sorted(RUN_CASES))
def test_a_tampered_run_json_is_refused_naming_the_file_and_path(run, tmp_path, case):
    change, *needles = RUN_CASES[case]
    doc = json.loads((run / "run.json").read_text())
    doc.update(change)
    (run / "run.json").write_text(json.dumps(doc))
    (run / "manifest.json").unlink()
    for args in (("validate", run, "--against", "analytical"), ("report", run),
                 ("compare", run, "--out", tmp_path / "cmp")):
        _refused(run_in_process(*args), *needles)


def _with_cell(run, column, value):
    lines = (run / "stages.csv").read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[1].split(",")
    cells[header.index(column)] = value
    lines[1] = ",".join(cells)
    (run / "stages.csv").write_text("\n".join(lines) + "\n")
    (run / "manifest.json").unlink()


@pytest.mark.parametrize("column,value,what", [
    ("permeability_D", "abc", "not a number"), ("permeability_D", "1e308", "out of range"),
    ("conductivity_mDft", "-5", "out of range"), ("conductivity_mDft_u", "-1", "out of range"),
    ("width_mm", "inf", "out of range"),
])
def test_a_tampered_stages_csv_names_the_file_line_and_column(run, tmp_path, column, value, what):
    _with_cell(run, column, value)
    for args in (("validate", run, "--against", "analytical"), ("report", run),
                 ("compare", run, "--out", tmp_path / "cmp")):
        _refused(run_in_process(*args), "stages.csv, line 2", f"column '{column}'", what)


def _netcdf3_declaring(path, records):
    """A netCDF-3 file of one float64 variable on the record dimension, its header declaring ``records``."""
    import netCDF4
    import numpy as np

    with netCDF4.Dataset(path, "w", format="NETCDF3_CLASSIC") as nc:
        nc.createDimension("time", None)
        v = nc.createVariable("time", "f8", ("time",))
        w = nc.createVariable("flow_rate", "f8", ("time",))
        v[:] = np.arange(2.0)
        w[:] = np.arange(2.0)
    data = bytearray(path.read_bytes())
    data[4:8] = records.to_bytes(4, "big")  # numrecs follows the magic 'CDF\x01'
    path.write_bytes(bytes(data))


def test_a_records_nc_declaring_more_records_than_it_holds_is_refused_quickly(run):
    """705 bytes declaring 5.5e8 records: refused at once under a 4 GB address-space limit (the CPU time of
    the refusal itself, after the readers' imports, so a loaded machine does not decide it)."""
    nc = run / "records.nc"
    _netcdf3_declaring(nc, 550_000_000)
    assert nc.stat().st_size < 1000
    (run / "manifest.json").unlink()
    code = textwrap.dedent(f"""
        import resource, time, warnings
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
        warnings.simplefilter("ignore")
        import labkit
        import netCDF4, xarray  # noqa: F401  (what reading records.nc imports, outside the measured part)
        from labkit.errors import RunDataError
        t0 = time.process_time()
        try:
            labkit.open_run({str(run)!r}).records
        except RunDataError as exc:
            print("refused", round(time.process_time() - t0, 2), exc)
    """)
    import subprocess

    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("refused"), res.stdout + res.stderr
    assert float(res.stdout.split()[1]) < 10
    assert "records.nc" in res.stdout and "declares" in res.stdout


def test_a_records_nc_that_is_no_netcdf_is_refused_naming_it(run):
    import labkit
    from labkit.errors import RunDataError

    (run / "records.nc").write_bytes(b"CDF\x01" + b"\xff" * 40)
    (run / "manifest.json").unlink()
    with pytest.warns(UserWarning):
        r = labkit.open_run(run)
    with pytest.raises(RunDataError, match="records.nc"):
        _ = r.records


# --- compare ------------------------------------------------------------------------------------

def test_compare_a_with_a_counts_the_run_once(run, tmp_path):
    res = run_in_process("compare", run, run, str(run) + "/", "--out", tmp_path / "cmp")
    assert res.returncode == 0, res.stderr
    assert "compared once" in res.stderr and "compared 1 run" in res.stdout
    import pandas as pd

    groups = pd.read_csv(tmp_path / "cmp" / "groups.csv")
    assert (groups["n"] == 1).all()


def test_compare_leaves_out_a_negative_or_missing_u_and_an_infinite_value_of_a_run_in_memory(run, tmp_path):
    """A run in memory is not read from a file: its values that are no measurement are left out, with a note."""
    import numpy as np

    from labkit.workflows import load_run
    from labkit.workflows.compare import CompareNote, collect, groups_table, compare_table, side_by_side

    a, b = load_run(run), load_run(run)
    a.stages = a.stages.assign(kind="test")
    b.stages = b.stages.assign(kind="test", conductivity_mDft_u=-3.0)
    c = load_run(run)
    c.stages = c.stages.assign(kind="test", conductivity_mDft=1e308)
    with pytest.warns(CompareNote, match="left out"):
        entries = collect([a, b])
        table = side_by_side(entries)
    assert np.isfinite(table["run_run_u"]).all() and len(table) == 1  # labelled by their folder's name
    assert np.isnan(table["run_run_2_u"]).all() and table["run_run_2_consistent"].isna().all()
    with pytest.warns(CompareNote):
        groups = groups_table(compare_table(collect([a, c])))
    assert np.isfinite(groups["std"].dropna()).all()
    kwf = groups[groups["quantity"] == "conductivity_mDft"]
    assert list(kwf["n"]) == [1] and kwf["max"].iloc[0] < 1e6  # run c's 1e308 left out
    assert (groups[groups["quantity"] == "permeability_D"]["n"] == 2).all()


def test_a_nan_u_in_stages_csv_is_an_empty_cell_in_side_by_side(run, tmp_path):
    import pandas as pd

    other = tmp_path / "b"
    shutil.copytree(run, other)
    for folder in (run, other):
        lines = (folder / "stages.csv").read_text().splitlines()
        header = lines[0].split(",")
        cells = lines[1].split(",")
        cells[header.index("kind")] = "test"
        if folder == other:
            cells[header.index("conductivity_mDft_u")] = "nan"
        (folder / "stages.csv").write_text("\n".join([lines[0], ",".join(cells)]) + "\n")
        (folder / "manifest.json").unlink()
    res = run_in_process("compare", run, other, "--out", tmp_path / "cmp")
    assert res.returncode == 0, res.stderr
    table = pd.read_csv(tmp_path / "cmp" / "side_by_side.csv")
    assert table["run_b_u"].isna().all() and table["run_b_consistent"].isna().all()


# --- Run.source -----------------------------------------------------------------------------------

def test_open_run_source_names_the_log_and_folder_the_folder(run):
    import labkit

    r = labkit.open_run(run)
    assert r.source == LOG.name and r.folder == run
    assert repr(r).startswith(f"<labkit.Run {LOG.name}:")


@pytest.mark.e2e  # headless Chromium prints the PDF
@pytest.mark.skipif(shutil.which("pdftotext") is None, reason="needs pdftotext (poppler-utils)")
def test_report_pdf_after_validate_holds_the_validation(run):
    import subprocess

    from labkit.present.pdf import find_chromium

    if find_chromium() is None:
        pytest.skip("needs chromium")
    run_in_process("validate", run, "--against", "analytical", check=True)
    html = (run / "report.html").read_bytes()
    res = run_in_process("report", run, "--pdf", timeout=300)
    assert res.returncode == 0, res.stderr
    assert (run / "report.html").read_bytes() == html
    text = subprocess.run(["pdftotext", str(run / "report.pdf"), "-"], capture_output=True, text=True,
                          check=True).stdout
    assert "Differences" in text and "Verdict" in text  # the validation's sections are in the one report
    files = json.loads((run / "manifest.json").read_text())["files"]
    assert files["report.pdf"]["written_by"] == "report" and files["report.html"]["written_by"] == "validate"


def test_process_with_out_names_the_log_as_source_and_the_folder_as_folder(tmp_path):
    import labkit

    r = labkit.process(LOG, CONFIG, out=tmp_path / "out")
    assert r.source == str(LOG) and r.folder == tmp_path / "out"
    assert labkit.open_run(tmp_path / "out").source == LOG.name


def test_compare_product_into_the_catalog_database_is_refused(tmp_path):
    data = tmp_path / "data"
    run_in_process("catalog", "add", LOG, "--data", data, check=True)
    (data / "product.csv").unlink(missing_ok=True)
    os.link(data / "catalog.sqlite", tmp_path / "product.csv")
    before = _hashes(data / "catalog.sqlite")
    _refused(run_in_process("compare", "--product", "MaxPROP", "--data", data, "--out", tmp_path),
             "product.csv", "catalog.sqlite")
    assert _hashes(data / "catalog.sqlite") == before


def test_a_folder_being_written_for_the_first_time_is_not_read(run):
    """The manifest is written last: a folder without one whose writer holds the lock is refused."""
    import labkit
    from labkit import storage
    from labkit.errors import RunDataError

    (run / "manifest.json").unlink()
    with storage.FolderLock(run), pytest.raises(RunDataError, match="being written by another process"):
        labkit.open_run(run)


def test_a_validation_changed_by_hand_is_refused_and_deleting_it_lets_validate_run_again(run):
    run_in_process("validate", run, "--against", "analytical", check=True)
    with (run / "validation.csv").open("a") as fh:
        fh.write("1,2,3\n")
    line = _refused(run_in_process("report", run), "validation.csv", "delete it and run 'labkit validate' again")
    assert "does not belong" in line
    (run / "validation.csv").unlink()
    (run / "report.html").unlink()
    run_in_process("validate", run, "--against", "analytical", check=True)
    files = json.loads((run / "manifest.json").read_text())["files"]
    assert files["validation.csv"]["sha256"] == hashlib.sha256((run / "validation.csv").read_bytes()).hexdigest()
