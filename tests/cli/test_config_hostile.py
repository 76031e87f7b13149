"""Hostile and extreme configurations, options and output folders: one clear line, exit 2.

Each case runs the command line (:func:`labkit.cli.main` in this interpreter) and asserts: exit
status 2, exactly one line on stderr starting ``labkit: error:``, no traceback, no output folder
left behind, and a bounded run (stopped after ``BOUND_S`` seconds, so a regression fails instead
of hanging).  None of these configurations is read past its first megabyte, so the memory cap is
kept for the one case run through the real entry point in a child process
(:func:`test_the_real_entry_point_is_bounded_too`).
"""
import os
import resource
from pathlib import Path

import pytest

from cli_runner import run_in_process, run_subprocess
from repo_paths import SAMPLE

LOG = SAMPLE / "table7_lab_export.txt"
BOUND_S = 90
MEMORY_BYTES = 3 * 1024**3  # numpy, pandas, xarray and netCDF4 need ~1 GB of address space


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


def run(*args):
    return run_in_process(*args, timeout=BOUND_S)


def assert_one_line_error(proc, *needles, max_length=1000):
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("labkit: error: "), proc.stderr[:2000]
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    assert max_length is None or len(lines[0]) < max_length  # a 100 kB value is not echoed back
    for needle in needles:
        assert needle in lines[0], lines[0]


def process_with_config(tmp_path, text, *needles):
    cfg = tmp_path / "run.toml"
    cfg.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    proc = run("process", LOG, "--config", cfg, "--out", out, "--quiet")
    assert_one_line_error(proc, "run.toml", *needles)
    assert not out.exists()


# ---------------------------------------------------------------- quantities
@pytest.mark.parametrize("value, needle", [
    ('"' + "1" * 100_000 + ' in"', "too long (100,003 characters"),  # pint would take minutes
    ('"' + "1" * 10_000 + ' in"', "too long (10,003 characters"),  # parsed as inf before
    ('"1e400 in"', "is not a finite quantity"),
    ('"nan in"', "is not a finite quantity"),
    ("nan", "is not a finite number"),
    ("inf", "is not a finite number"),
    ("-inf", "is not a finite number"),
    ('"1 in**400"', "power that large overflows"),
    ('"1 km**400"', "power that large overflows"),
    ("-1.5", "cell.flow_width"),
    ("0", "cell.flow_width"),
    ('"0 in"', "must be above 0 in"),
    ('"-38.35 mm"', "must be above 0 in"),
    ('"38.35 s"', "is not a length; expected a length, e.g. in or mm"),
    ('"38.35 mmm"', "cannot read '38.35 mmm' as a quantity; expected a length, e.g. in or mm"),
    ('"[" ', "cell.flow_width"),
])
def test_flow_width(tmp_path, value, needle):
    process_with_config(tmp_path, f"[cell]\nflow_width = {value}\n", needle)


@pytest.mark.parametrize("text, needle", [
    ("[cell]\nport_spacing = 0\n", "cell.port_spacing"),
    ('[cell]\nport_spacing = "-5 in"\n', "cell.port_spacing"),
    ('[cores]\nthickness = "0 mm"\n', "cores.thickness"),
    ('[proppant]\ndiameter = "nan mm"\n', "proppant.diameter"),
    ("[stages]\nmin_hold = 0\n", "stages.min_hold"),
    ("[fluid]\nsalinity_wt_percent = nan\n", "fluid.salinity_wt_percent"),
    ('[fluid]\nviscosity_method = "' + "x" * 50_000 + '"\n', "fluid.viscosity_method"),
    ("[cell]\nflow_width = = 1\n", "line 2, column"),
])
def test_other_geometry_and_values(tmp_path, text, needle):
    process_with_config(tmp_path, text, needle)


def test_salinity_nan_on_the_command_line(tmp_path):
    proc = run("process", LOG, "--salinity", "nan", "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(proc, "fluid.salinity_wt_percent", "not a finite number")


def test_the_real_entry_point_is_bounded_too(tmp_path):
    """``python -m labkit`` in a child process with the time and address-space caps: the 100 kB
    quantity that pint would take minutes over."""
    cfg = tmp_path / "run.toml"
    cfg.write_text('[cell]\nflow_width = "' + "1" * 100_000 + ' in"\n', encoding="utf-8")
    proc = run_subprocess("process", LOG, "--config", cfg, "--out", tmp_path / "out", "--quiet", timeout=BOUND_S,
                          preexec_fn=_limit)
    assert_one_line_error(proc, "run.toml", "too long (100,003 characters")
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------- configuration files
def test_config_that_is_not_a_regular_file(tmp_path):
    for bad, needle in ((Path("/dev/zero"), "not a regular file"), (tmp_path, "a folder")):
        proc = run("process", LOG, "--config", bad, "--out", tmp_path / "out", "--quiet")
        assert_one_line_error(proc, str(bad), needle)
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # opening it for reading would block for ever
    proc = run("process", LOG, "--config", fifo, "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(proc, "fifo.toml", "not a regular file")


def test_config_too_large_or_nested_too_deeply(tmp_path):
    big = tmp_path / "big.toml"
    big.write_bytes(b"# padding\n" * 200_000)
    proc = run("process", LOG, "--config", big, "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(proc, "big.toml", "at most 1,000,000 bytes")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 50_000 + "]" * 50_000, encoding="utf-8")
    proc = run("process", LOG, "--config", deep, "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(proc, "deep.json")


def test_config_that_is_not_a_mapping(tmp_path):
    cfg = tmp_path / "list.json"
    cfg.write_text("[1, 2]", encoding="utf-8")
    proc = run("process", LOG, "--config", cfg, "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(proc, "list.json", "must be a table of keys")


# ------------------------------------------------------------- units in logs
def test_overlong_header_unit_and_overflowing_power(tmp_path):
    rows = "".join(f"{i * 60}\t2400\t400\t4.6\t4.6\t2.6\t0.2\t121\n" for i in range(20))
    for unit, needle in (("1" * 100_000, "characters"), ("m**400", "m**400")):
        log = tmp_path / "log.tsv"
        log.write_text(f"time [s]\tPc [psi]\tPp [psi]\twf1 [{unit}]\twf2 [mm]\tQ [ml/min]\tdp [mbar]\tT [°C]\n" + rows,
                       encoding="utf-8")
        proc = run("process", log, "--out", tmp_path / "out", "--quiet")
        # the header cell's length is capped by the reader (io), not here: only exit 2 and one line
        assert_one_line_error(proc, "log.tsv", needle, max_length=None)
        assert not (tmp_path / "out").exists()


def test_overflowing_power_in_a_column_map(tmp_path):
    cmap = tmp_path / "map.json"
    cmap.write_text('{"columns": {"wf1 [mm]": {"channel": "width_1", "unit": "mm**400"}}}', encoding="utf-8")
    proc = run("process", LOG, "--column-map", cmap, "--out", tmp_path / "out", "--quiet")
    assert_one_line_error(proc, "mm**400")  # io's message names the unit (no "internal error")


# ------------------------------------------------------------ output folders
def test_output_folder_that_cannot_be(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder", encoding="utf-8")
    cases = [(a_file, "is an existing file"), (a_file / "sub", "which is a file"),
             (Path("/proc/labkit-out"), "virtual file system"), (Path("/sys/labkit-out"), "virtual file system"),
             (tmp_path / ("x" * 300), "File name too long")]
    for out, needle in cases:
        proc = run("process", LOG, "--config", SAMPLE / "table7_run.toml", "--out", out, "--quiet")
        assert_one_line_error(proc, str(out)[:50], needle)
    assert a_file.read_text(encoding="utf-8") == "not a folder"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes to read-only folders")
def test_output_folder_not_writable(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        proc = run("process", LOG, "--out", ro / "out", "--quiet")
        assert_one_line_error(proc, "not writable")
    finally:
        ro.chmod(0o700)


def test_a_quantity_read_before_is_still_checked_against_each_fields_unit_and_bounds():
    """Configurations read their quantities through a cache of the process (``config._read_quantity``):
    text read for one field is still checked against another field's unit and bounds, and the error
    names that field."""
    from labkit.config import ConfigError, RunConfig

    assert RunConfig.from_dict({"cell": {"port_spacing": "5 in"}}).si("cell", "port_spacing") == pytest.approx(0.127)
    with pytest.raises(ConfigError, match=r"stages\.conditioning_below = '5 in' is not"):
        RunConfig.from_dict({"stages": {"conditioning_below": "5 in"}})
    assert RunConfig.from_dict({"qc": {"hold_duration_tolerance": "-1 h"}}).si("qc", "hold_duration_tolerance") == -3600
    with pytest.raises(ConfigError, match=r"averaging\.skip_start = '-1 h' must be at least 0 h"):
        RunConfig.from_dict({"averaging": {"skip_start": "-1 h"}})
