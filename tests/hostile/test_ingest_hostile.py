"""Hostile and extreme logs through ``labkit process``, each in a child process with
a memory limit (``resource.setrlimit``), so that a bomb can never put the test machine at risk.

Each case must end with exit code 2, exactly one line on stderr (``labkit: error: ...`` naming
what was wrong), no traceback, no output folder, and within generous time and memory bounds
(safety nets, not benchmarks: a hang or a blow-up fails, a slow machine does not).  Logs and run
folders that read but must say something (no permeability, a thousands separator, a byte order
mark, a broken stages.csv) are small and run in this interpreter (:func:`labkit_says`).
"""
import os
from pathlib import Path
import re
import subprocess
import sys
import threading

import numpy as np
import pytest

from ingest_corpus import CASES, HEADER, log_text, rows

# most cases are a memory-capped child interpreter (a few seconds each)
pytestmark = pytest.mark.slow

SEED = 16
ADDRESS_SPACE = 3 << 30  # bytes: the child's whole virtual memory (imports of the stack need ~1.5 GB)
CPU_SECONDS = 120
MAX_RSS_MB = 1200
CHILD = """
import atexit, os, resource, runpy, sys
resource.setrlimit(resource.RLIMIT_AS, ({mem}, {mem}))
resource.setrlimit(resource.RLIMIT_CPU, ({cpu}, {cpu}))
def _peak():  # this program's own peak (VmHWM): ru_maxrss would also count the forking parent's pages
    with open("/proc/self/status") as fh, open(os.environ["LABKIT_TEST_PEAK_FILE"], "w") as out:
        out.write(next(line.split()[1] for line in fh if line.startswith("VmHWM:")))
atexit.register(_peak)
sys.argv = ["labkit", *sys.argv[1:]]
runpy.run_module("labkit", run_name="__main__")
"""


def rss_mb_of(args):
    """Peak RSS [MB] of one limited run (os.wait4 on the child)."""
    import tempfile

    code = CHILD.format(mem=ADDRESS_SPACE, cpu=CPU_SECONDS)
    peak_file = tempfile.NamedTemporaryFile(prefix="labkit-peak-", delete=False).name
    proc = subprocess.Popen([sys.executable, "-c", code, *map(str, args)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=dict(os.environ, LABKIT_TEST_PEAK_FILE=peak_file))
    watchdog = threading.Timer(3 * CPU_SECONDS, proc.kill)  # a blocked read cannot hang the suite
    watchdog.start()
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    watchdog.cancel()
    proc.returncode = os.waitstatus_to_exitcode(status)
    assert proc.returncode != -9, f"labkit {args} did not finish within {3 * CPU_SECONDS} s (killed)"
    try:
        peak_kb = float(Path(peak_file).read_text() or usage.ru_maxrss)
    finally:
        os.unlink(peak_file)
    return proc.returncode, err.decode("utf-8", "replace"), peak_kb / 1024


def labkit_says(args):
    """``(exit code, stderr)`` of ``labkit ARGS`` run in this interpreter, for small inputs that read."""
    from cli_runner import run_in_process

    proc = run_in_process(*args)
    return proc.returncode, proc.stderr


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_log_is_one_clear_error(tmp_path, case):
    build, extra, fragment = CASES[case]
    path = build(tmp_path, np.random.default_rng(SEED))
    out = tmp_path / "out"
    rc, err, rss = rss_mb_of(["process", path, "--out", out, "--quiet", *extra])
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("labkit: error: "), err
    assert "Traceback" not in err and "internal error" not in err
    assert fragment in lines[0], lines[0]
    assert len(lines[0]) < 1000  # one readable line, even for a 100 kB header cell
    assert not out.exists()  # no half-written output folder
    assert rss < MAX_RSS_MB, f"{case}: peak RSS {rss:.0f} MB"


def test_decompressed_cap_from_the_environment(tmp_path):
    build, _, _ = CASES["gz_bomb"]
    path = build(tmp_path, np.random.default_rng(SEED))
    code = CHILD.format(mem=ADDRESS_SPACE, cpu=CPU_SECONDS)
    proc = subprocess.run([sys.executable, "-c", code, "process", str(path), "--out", str(tmp_path / "o"), "--quiet"],
                          capture_output=True, text=True, timeout=3 * CPU_SECONDS,
                          env={**os.environ, "LABKIT_MAX_DECOMPRESSED_MB": "8"})
    assert proc.returncode == 2 and "expands to more than 8 MB" in proc.stderr


def test_a_bomb_under_the_cap_reads_in_bounded_memory(tmp_path):
    """The same 60 MB of rows, allowed: streamed, so memory stays near the numbers' size (~0.1 GB)."""
    build, _, _ = CASES["gz_bomb"]
    path = build(tmp_path, np.random.default_rng(SEED))
    rc, err, rss = rss_mb_of(["process", path, "--out", tmp_path / "o", "--quiet", "--viscosity", "mccain"])
    assert rc == 0, err
    assert rss < MAX_RSS_MB


def test_thousands_separator_in_a_psi_column_is_a_warning_naming_the_column(tmp_path):
    rng = np.random.default_rng(SEED)
    lines = []
    for i, f in enumerate(rows(rng, 300)):
        cells = f.split("\t")
        pc = 2400 + i % 7 if i % 50 else 950  # 2,401 psi written "2.401"; 950 psi written "950"
        cells[1] = f"{pc:,}".replace(",", ".")
        cells[2] = "400"
        lines.append("\t".join(cells))
    path = tmp_path / "thousands.tsv"
    path.write_text("# SYNTHETIC\n" + HEADER + "\n" + "\n".join(lines) + "\n")
    rc, err = labkit_says(["process", path, "--out", tmp_path / "o", "--quiet", "--viscosity", "mccain"])
    assert re.search(r"column 'Pc \[psi\]': values such as '2\.40\d' look written with a thousands separator", err)
    assert "column 'Pp [psi]'" not in err


def test_decimal_point_file_with_ordinary_three_decimal_widths_gets_no_such_warning(tmp_path):
    path = tmp_path / "plain.tsv"
    path.write_text(log_text(np.random.default_rng(SEED), 300))
    rc, err = labkit_says(["process", path, "--out", tmp_path / "o", "--quiet", "--viscosity", "mccain"])
    assert rc == 0, err
    assert "thousands separator" not in err


# -- time bounds of the bombs, gzip trailers, byte order marks, run-folder cells ------------------------

TIMED = """
import resource, sys, time
resource.setrlimit(resource.RLIMIT_AS, ({mem}, {mem}))
resource.setrlimit(resource.RLIMIT_CPU, ({cpu}, {cpu}))
import pandas, xarray  # imported before the clock starts: the bound is on the refusal, not on imports
from labkit.errors import LabkitError
from labkit.io import read_log
start = time.process_time()
try:
    read_log(sys.argv[1])
except LabkitError as exc:
    print(f"{{time.process_time() - start:.3f}} {{exc}}")
else:
    print("read")
"""


@pytest.mark.parametrize("case, seconds", [("xlsx_row_bomb", 5.0), ("xlsx_too_many_rows", 5.0),
                                           ("xlsx_sparse_corner", 5.0), ("gz_ratio_bomb", 2.0)])
def test_a_bomb_is_refused_within_its_time_bound(tmp_path, case, seconds):
    """The targets: an .xlsx bomb refused within 5 s, a gzip bomb within 2 s of CPU time (the read, in a
    capped child; CPU time, not wall time, so that other work on the machine does not count; a 2-core
    machine measures 0.0-0.1 s for the ratio checks, ~3 s for the row scan)."""
    build, _, fragment = CASES[case]
    path = build(tmp_path, np.random.default_rng(SEED))
    proc = subprocess.run([sys.executable, "-c", TIMED.format(mem=ADDRESS_SPACE, cpu=CPU_SECONDS), str(path)],
                          capture_output=True, text=True, timeout=3 * CPU_SECONDS)
    took, _, message = proc.stdout.strip().partition(" ")
    assert fragment in message, proc.stdout + proc.stderr
    assert float(took) < seconds, f"{case}: refused after {took} s"


def test_a_single_member_gzip_over_the_cap_is_refused_by_its_trailer(tmp_path):
    """ISIZE says 300 MB: refused before a byte is decompressed (with a 100 MB cap)."""
    path = CASES["gz_ratio_bomb"][0](tmp_path, np.random.default_rng(SEED))
    rc, err, rss = rss_mb_of(["process", path, "--out", tmp_path / "o", "--quiet", "--max-decompressed-mb", "100"])
    assert rc == 2 and "expands to more than 100 MB" in err, err
    assert rss < 400  # nothing was decompressed into memory


@pytest.mark.parametrize("bom, codec", [(b"\xfe\xff", "utf-16-be"), (b"\xff\xfe", "utf-16-le")])
def test_utf16_with_a_bom_is_read_in_the_byte_order_it_names(tmp_path, bom, codec):
    path = tmp_path / "utf16.tsv"
    path.write_bytes(bom + log_text(np.random.default_rng(SEED), 300).encode(codec))
    out = tmp_path / "o"
    rc, err = labkit_says(["process", path, "--out", out, "--quiet", "--viscosity", "mccain"])
    assert rc == 0, err
    import json

    run = json.loads((out / "run.json").read_text())
    assert run["ingest"]["encoding"] == codec and run["row_count"] == 300


def test_a_non_numeric_cell_of_stages_csv_names_file_line_and_column(tmp_path):
    """labkit report and validate on a stages.csv with 'abc' in a permeability cell: exit 2, one line."""
    header = "stage,kind,closure_stress_psi,width_mm,permeability_D,conductivity_mDft"
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "stages.csv").write_text(f"{header}\n1,test,2000,4.6,540,8200\n2,test,4000,4.4,abc,6100\n")
    for command in (["report", folder, "--out", tmp_path / "r"], ["validate", folder, "--against", "analytical",
                                                                 "--out", tmp_path / "v"]):
        rc, err = labkit_says(command)
        assert rc == 2, err
        assert err.strip().count("\n") == 0 and "Traceback" not in err
        assert "stages.csv, line 3, column 'permeability_D': not a number (found 'abc')" in err, err


def test_a_stages_row_of_another_field_count_names_its_line(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "stages.csv").write_text("stage,closure_stress_psi,permeability_D\n1,2000,540\n2,4000,410,7\n")
    rc, err = labkit_says(["report", folder, "--out", tmp_path / "r"])
    assert rc == 2 and "stages.csv, line 3: 4 fields where the header has 3" in err, err


def _no_permeability_log(tmp_path, name, cell):
    """200 records at a steady 2,000 psi in which one channel is replaced by ``cell(i)``."""
    lines = []
    for i in range(2000):
        values = {"Pc": "2400", "Pp": "400", "Q": "2.6", "dp": "12", "T": "121.1"}
        values.update(cell(i))
        lines.append(f"{10 * i}\t{values['Pc']}\t{values['Pp']}\t4.7\t4.69\t{values['Q']}\t{values['dp']}\t"
                     f"{values['T']}")
    path = tmp_path / name
    path.write_text("# SYNTHETIC\n" + HEADER.replace("[hh:mm:ss]", "[s]") + "\n" + "\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("name, cell, reason", [
    ("no_flow.tsv", lambda i: {"Q": ""}, "no value in flow_rate (every record)"),
    ("negative_dp.tsv", lambda i: {"dp": "-12"}, "records with dp at or below the resolution"),
    # kelvin in a degC column: 394.25 "degC" at 435 psig, steam
    ("kelvin.tsv", lambda i: {"T": "394.25", "Pp": "435"}, "where water boils at 2"),
])
def test_a_run_without_any_permeability_says_why_even_when_quiet(tmp_path, name, cell, reason):
    path = _no_permeability_log(tmp_path, name, cell)
    rc, err = labkit_says(["process", path, "--out", tmp_path / "o", "--quiet"])
    warning = [line for line in err.splitlines() if "no stage has a permeability" in line]
    assert rc == 0 and len(warning) == 1, err
    assert warning[0].startswith(f"labkit: warning: {name}: no stage has a permeability: ") and reason in warning[0]
    if name == "kelvin.tsv":  # the state and the boiling point are a finding in qc.json too
        import json

        findings = json.loads((tmp_path / "o" / "qc.json").read_text(encoding="utf-8"))["findings"]
        assert any("steam, not liquid brine" in f["message"] and "water boils at" in f["message"] for f in findings)
    rc, err = labkit_says(["process", path, "--out", tmp_path / "strict", "--quiet", "--strict"])
    assert rc == 3, err
    assert (tmp_path / "strict" / "stages.csv").exists()  # the outputs are written all the same


def test_steam_names_the_state_and_the_boiling_point():
    """394.25 degC at 3.10 MPa: water boils at about 235.7 degC there (IAPWS-95 steam tables:
    T_sat(3.0 MPa) = 233.86 degC, T_sat(3.5 MPa) = 242.56 degC) and none is liquid above 373.95 degC."""
    from labkit.fluids.water import liquid_range_finding

    text = liquid_range_finding(np.full(3, 394.25 + 273.15), np.full(3, 3.10e6))
    assert text.startswith("3 of 3 states are steam, not liquid brine: up to 394.2 degC at 3.1 MPa absolute")
    boil = float(text.split("water boils at ")[1].split(" degC")[0])
    assert 233.86 < boil < 242.56
    assert "kelvin in a degC column" in text
    assert liquid_range_finding(np.array([394.25]), np.array([0.5e6])) is None  # 121.1 degC at 5 bar: liquid


def test_comma_thousands_without_decimals_name_the_likely_cause(tmp_path):
    """'2,400' psi in a log with no decimal point anywhere is read as 2.4 (a decimal comma): the
    error that follows names the column that looks written with thousands separators."""
    lines = [f"{10 * i}\t{2400 + i % 7:,}\t400\t4700\t4690\t3\t12\t121" for i in range(581)]
    path = tmp_path / "thousands.tsv"
    path.write_text("# SYNTHETIC\n" + HEADER.replace("[hh:mm:ss]", "[s]").replace("[mm]", "[um]") + "\n"
                    + "\n".join(lines) + "\n")
    rc, err = labkit_says(["process", path, "--out", tmp_path / "o", "--quiet", "--viscosity", "mccain"])
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "the net closure stress is negative in all 581 records" in err
    assert "likely cause: column 'Pc [psi]': values such as '2,400' look written with a thousands separator" in err
