"""The command line: contract outputs, exit codes, no tracebacks, lazy imports."""
import csv
import json
import subprocess
import sys

import pytest

from cli_runner import run_subprocess

HEAVY = ("pandas", "xarray", "CoolProp", "scipy", "streamlit", "netCDF4", "pint")


def imported_after(code):
    """Modules of HEAVY imported by running ``code`` in a fresh interpreter."""
    probe = (
        "import sys\n"
        f"{code}\n"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return set(filter(None, proc.stdout.rstrip("\n").split("\n")[-1].split(",")))


def test_import_labkit_is_light():
    assert imported_after("import labkit") == set()


def test_every_package_and_module_of_labkit_imports():
    import importlib
    import pkgutil

    import labkit

    names = [m.name for m in pkgutil.iter_modules(labkit.__path__, "labkit.") if m.name != "labkit.__main__"]
    assert {"labkit.io", "labkit.reduction", "labkit.workflows", "labkit.cli"} <= set(names)
    for name in names:
        assert importlib.import_module(name).__name__ == name


def test_help_imports_no_heavy_package():
    code = ("from labkit.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "for sub in (['process', '--help'], ['bench', 'viscosity', '--help']):\n"
            "    try:\n        main(sub)\n    except SystemExit:\n        pass")
    assert imported_after(code) & {"pandas", "xarray", "CoolProp", "scipy", "streamlit"} == set()


def test_help_documents_every_process_flag(cli):
    out = cli("process", "--help", check=True).stdout
    for flag in ("--config", "--viscosity", "--salinity", "--out", "--skip-bad-rows", "iso-table", "mccain",
                 "reference", "auto"):
        assert flag in out


@pytest.mark.slow
def test_process_mccain_never_imports_coolprop(sample_dir, tmp_path):
    code = ("import warnings; warnings.simplefilter('ignore')\n"
            "from labkit.cli import main\n"
            f"rc = main(['process', {str(sample_dir / 'table7_lab_export.txt')!r}, '--config', "
            f"{str(sample_dir / 'table7_run.toml')!r}, '--viscosity', 'mccain', '--out', {str(tmp_path)!r}, '--quiet'])\n"
            "assert rc == 0")
    assert "CoolProp" not in imported_after(code)


@pytest.mark.slow
def test_process_sample_run_writes_contract_outputs(sample_dir, tmp_path, cli):
    proc = cli("process", sample_dir / "synthetic_run.tsv.gz", "--config", sample_dir / "synthetic_run.toml",
               "--out", tmp_path, check=True)
    assert "Closure stress" in proc.stdout and "10,000" in proc.stdout  # human headers, thousands separators
    with open(tmp_path / "stages.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    contract = ["stage", "closure_stress_psi", "hold_hours", "temperature_C", "viscosity_cP", "width_mm",
                "permeability_D", "conductivity_mDft", "n_records"]
    assert set(contract) <= set(rows[0])
    assert {"permeability_D_std", "multirate_permeability_D", "multirate_r2",
            "multirate_intercept_fraction"} <= set(rows[0])
    assert len(rows) == 6
    qc = json.loads((tmp_path / "qc.json").read_text())
    assert {"checks", "findings", "segments"} <= set(qc)
    import xarray as xr

    with xr.open_dataset(tmp_path / "records.nc") as ds:
        assert ds.sizes["time"] > 50_000
        for var in ("closure_stress", "width", "viscosity", "permeability", "conductivity", "qc_flags"):
            assert var in ds
        assert ds["permeability"].attrs["units"] == "m2"
        assert ds.attrs["source_sha256"] == qc["source_sha256"]


def test_process_default_out_dir_beside_log(tmp_path, sample_dir, cli):
    log = tmp_path / "run.txt"
    log.write_bytes((sample_dir / "table7_lab_export.txt").read_bytes())
    cli("process", log, "--config", sample_dir / "table7_run.toml", "--quiet", check=True)
    assert (tmp_path / "run_processed" / "stages.csv").exists()


@pytest.mark.parametrize(
    "content, message",
    [
        ("time [s]\tT [°C]\n0\t21\n10\tabc\n", "line 3, column 'T [°C]': not a number (found 'abc')"),
        ("", "the file is empty"),
        ("time [s]\tPc [psi]\n0\t2400\n", "missing channel"),
    ],
)
def test_bad_input_exits_2_without_traceback(tmp_path, content, message, cli):
    log = tmp_path / "bad.txt"
    log.write_text(content, encoding="utf-8")
    proc = cli("process", log, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert message in proc.stderr and "bad.txt" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_the_real_entry_point_exits_with_the_command_s_status(tmp_path):
    """python -m labkit: 2 for bad input and for a usage error, 0 for --version."""
    proc = run_subprocess("process", tmp_path / "nope.txt")
    assert proc.returncode == 2 and "no such file" in proc.stderr and "Traceback" not in proc.stderr
    assert run_subprocess("process", "--no-such-flag").returncode == 2
    assert run_subprocess("--version").stdout.startswith("labkit ")


def test_missing_file_and_bad_config_exit_2(tmp_path, sample_dir, cli):
    proc = cli("process", tmp_path / "nope.txt")
    assert proc.returncode == 2 and "no such file" in proc.stderr
    cfg = tmp_path / "c.toml"
    cfg.write_text("[fluid]\nsalinity_wt_percent = -1\n")
    proc = cli("process", sample_dir / "table7_lab_export.txt", "--config", cfg)
    assert proc.returncode == 2 and "fluid.salinity_wt_percent" in proc.stderr and "Traceback" not in proc.stderr


def test_iso_table_at_250F_is_a_clear_error(sample_dir, tmp_path, cli):
    proc = cli("process", sample_dir / "synthetic_run.tsv.gz", "--viscosity", "iso-table", "--out", tmp_path)
    assert proc.returncode == 2 and "70-173 degF" in proc.stderr


def test_skip_bad_rows_cli(tmp_path, sample_dir, cli):
    lines = (sample_dir / "table7_lab_export.txt").read_text(encoding="utf-8").splitlines()
    lines[5] = lines[5].replace("50.8", "5O.8", 1)
    log = tmp_path / "t7bad.txt"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8")
    proc = cli("process", log, "--config", sample_dir / "table7_run.toml", "--out", tmp_path / "o")
    assert proc.returncode == 2 and "line 6" in proc.stderr
    proc = cli("process", log, "--config", sample_dir / "table7_run.toml", "--out", tmp_path / "o",
               "--skip-bad-rows", check=True)
    assert "skipped 1 bad row; line numbers: 6" in proc.stderr
    qc = json.loads((tmp_path / "o" / "qc.json").read_text())
    assert qc["skipped_rows"][0]["line"] == 6


@pytest.mark.slow
def test_bench_viscosity_writes_csv(tmp_path, cli):
    out = tmp_path / "bench.csv"
    proc = cli("bench", "viscosity", "--out", out, "--repeat", "1", check=True)
    assert "reference-grid" in proc.stdout
    with open(out, newline="") as fh:
        rows = {r["method"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"iso-table", "mccain", "reference-grid", "reference"}
    assert float(rows["reference-grid"]["max_rel_error"]) < 5e-4


def test_viscosity_choices_cli_schema_and_registry_agree():
    from labkit.cli import VISCOSITY_CHOICES, build_parser
    from labkit.config import load_schema
    from labkit.constants import VISCOSITY_CHOICES as ONE_TUPLE
    from labkit.fluids import METHOD_REGISTRY

    assert VISCOSITY_CHOICES is ONE_TUPLE
    enum = load_schema("run_config.schema.json")["properties"]["fluid"]["properties"]["viscosity_method"]["enum"]
    assert tuple(enum) == ONE_TUPLE
    assert ONE_TUPLE == ("auto",) + tuple(METHOD_REGISTRY)
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    flag = next(a for a in sub.choices["process"]._actions if a.dest == "viscosity")
    assert tuple(flag.choices) == ONE_TUPLE


def test_column_map_that_matches_nothing_is_an_error(sample_dir, tmp_path, cli):
    # the other-layout map has German headers; the Table 7 export has none of them
    proc = cli("process", sample_dir / "table7_lab_export.txt", "--column-map",
               sample_dir / "column_map_other_layout.json", "--out", tmp_path / "o", "--quiet")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "none of the column map's headers ('Zeit'" in proc.stderr and "column_map_other_layout.json" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_column_map_entries_not_found_are_a_warning(sample_dir, tmp_path, cli):
    cmap = tmp_path / "map.json"
    cmap.write_text(json.dumps({"columns": {"T [°C]": "temperature", "Nowhere [s]": "time"}}), encoding="utf-8")
    proc = cli("process", sample_dir / "table7_lab_export.txt", "--config", sample_dir / "table7_run.toml",
               "--column-map", cmap, "--out", tmp_path / "o", "--quiet", check=True)
    assert "column map entries not found in the header: 'Nowhere [s]'" in proc.stderr
    qc = json.loads((tmp_path / "o" / "qc.json").read_text())
    assert any("Nowhere [s]" in w for w in qc["ingest_warnings"])


def test_load_outputs_reads_back_what_process_file_wrote(sample_dir, tmp_path):
    import numpy as np

    from labkit.workflows import load_outputs, process_file

    result, out = process_file(sample_dir / "table7_lab_export.txt", config=sample_dir / "table7_run.toml",
                               out_dir=tmp_path / "o")
    back = load_outputs(out)
    assert list(back.stages.columns) == list(result.stages.columns)
    # stages.csv keeps 6 significant digits (547.004 for 547.00416): round-trip within 1e-6 relative
    np.testing.assert_allclose(back.stages["permeability_D"], result.stages["permeability_D"], rtol=1e-6)
    np.testing.assert_allclose(back.records["permeability"].values, result.records["permeability"].values,
                               rtol=1e-12)
    assert back.qc["source_sha256"] == back.metadata["sha256"] == result.metadata["sha256"]
    assert back.metadata["config"]["cell"]["flow_width"] == "38.35 mm"
    (out / "qc.json").unlink()
    from labkit.errors import RunDataError

    with pytest.raises(RunDataError, match="missing qc.json"):
        load_outputs(out)


def test_a_valid_configuration_is_validated_once_then_remembered(sample_dir, tmp_path, monkeypatch):
    import labkit.config as config
    from labkit.errors import ConfigError

    monkeypatch.setenv("LABKIT_CACHE_DIR", str(tmp_path / "cache"))
    config.load_config(sample_dir / "synthetic_run.toml")  # validated with jsonschema, then remembered
    assert len(list((tmp_path / "cache" / "valid").iterdir())) == 1
    validate = config._validate
    calls = []
    monkeypatch.setattr(config, "_validate", lambda *a: (calls.append(a), validate(*a)))
    config.load_config(sample_dir / "synthetic_run.toml")  # the same document: not validated again
    assert calls == []
    changed = tmp_path / "changed.toml"
    changed.write_text((sample_dir / "synthetic_run.toml").read_text() + "\n[qc]\nramp_rate_tolerance_percent = 20\n")
    config.load_config(changed)  # a different document is validated
    assert len(calls) == 1
    bad = {"fluid": {"viscosity_method": "nonsense"}}
    for _ in range(2):  # an invalid document is never remembered
        with pytest.raises(ConfigError, match="viscosity_method"):
            config.validate_against_schema(bad, "run_config.schema.json")
    assert len(calls) == 3
    assert len(list((tmp_path / "cache" / "valid").iterdir())) == 2  # the two valid documents
    assert config.validate_against_schema({"fluid": {"salinity_wt_percent": 2}}, "run_config.schema.json") is None
    with pytest.raises(ConfigError):  # 2 (an int) was valid; "2" (a string) is another document, and invalid
        config.validate_against_schema({"fluid": {"salinity_wt_percent": "2"}}, "run_config.schema.json")


def test_the_validation_cache_can_be_switched_off(sample_dir, tmp_path, monkeypatch):
    from labkit.config import cache_dir, load_config

    monkeypatch.setenv("LABKIT_CACHE_DIR", "0")
    assert cache_dir() is None
    load_config(sample_dir / "synthetic_run.toml")
    monkeypatch.setenv("LABKIT_CACHE_DIR", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"


@pytest.mark.parametrize("env,expected", [({}, "True"), ({"LABKIT_TUNE_MALLOC": "0"}, "False"),
                                          ({"MALLOC_MMAP_THRESHOLD_": "65536"}, "False")])
def test_the_allocator_tuning_is_applied_unless_switched_off_or_set_by_the_user(env, expected):
    import os
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        pytest.skip("glibc only")
    code = "from labkit.cli._allocator import tune_allocator; print(tune_allocator())"
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "LABKIT_TUNE"))}
    out = subprocess.run([sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == expected


def test_labkit_process_tunes_the_allocator_only_for_a_large_log(tmp_path, sample_dir):
    import os
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        pytest.skip("glibc only")
    big = tmp_path / "big.tsv"
    with open(big, "wb") as fh:  # sparse: 200 MB of size, no disk
        fh.truncate(200_000_000)
    code = ("import sys; from labkit.cli._allocator import tune_for_log; "
            "print([tune_for_log(p) for p in sys.argv[1:]])")
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "LABKIT_TUNE"))}
    out = subprocess.run([sys.executable, "-c", code, str(sample_dir / "table7_lab_export.txt"),
                          str(sample_dir / "synthetic_run.tsv.gz"), str(big), str(tmp_path)],
                         env=clean, capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[False, False, True, False]"  # small text, small gzip, 200 MB, a folder


def test_a_large_log_stops_numpy_asking_for_huge_pages_only_where_too_few_are_free():
    import os

    # numpy's own getter reads what numpy does (a test may look inside numpy; labkit sets numpy's documented
    # variable NUMPY_MADVISE_HUGEPAGE before numpy is imported)
    get = "from numpy._core.multiarray import _get_madvise_hugepage as get; print(get())"
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "LABKIT_TUNE", "NUMPY_MADVISE"))}

    def run(need, first="", **env):
        code = f"{first}from labkit.cli._allocator import skip_huge_pages; skip_huge_pages({need}); {get}"
        return subprocess.run([sys.executable, "-c", code], env={**clean, **env}, capture_output=True,
                              text=True, check=True).stdout.strip()

    if subprocess.run([sys.executable, "-c", get], env=clean, capture_output=True, text=True,
                      check=True).stdout.strip() == "False":
        pytest.skip("numpy does not ask for huge pages on this kernel")
    assert run(10**18) == "False"  # more than any machine has free in huge pages: switched off
    assert run(None) == "False"  # no estimate of the need: switched off
    assert run(10**18, NUMPY_MADVISE_HUGEPAGE="1") == "True"  # the user's choice stands
    assert run(10**18, LABKIT_TUNE_MALLOC="0") == "True"
    assert run(10**18, first="import numpy; ") == "True"  # numpy imported first: its switch is read already
    if os.path.exists("/proc/buddyinfo"):
        from labkit.cli._allocator import huge_blocks_reported

        # enough free: numpy's default stays, unless this machine's free huge blocks go back to its host
        assert run(0) == ("False" if huge_blocks_reported() else "True")
        assert run(0, first="import labkit.cli._allocator as a; a.huge_blocks_reported = lambda root: False; "
                   ) == "True"
        assert run(0, first="import labkit.cli._allocator as a; a.huge_blocks_reported = lambda root: True; "
                   ) == "False"


def _sys_tree(root, order=None, reported_kib=None, balloon=False):
    """A stand-in ``/sys`` with the page-reporting module's parameters and a virtio-balloon driver."""
    params = root / "module" / "page_reporting" / "parameters"
    params.mkdir(parents=True)
    if order is not None:
        (params / "page_reporting_order").write_text(f"{order}\n")
    if reported_kib is not None:
        (params / "reported_kib").write_text(f"{reported_kib}\n")
    driver = root / "bus" / "virtio" / "drivers" / "virtio_balloon"
    driver.mkdir(parents=True)
    (driver / "uevent").write_text("")
    if balloon:
        (driver / "virtio0").symlink_to(root)
    return str(root)


@pytest.mark.parametrize("order, reported_kib, balloon, expected", [
    (None, None, True, False),   # no free page reporting in this kernel
    (10, 5, True, False),        # reports only blocks larger than a huge page
    (9, 1_065_591_564, False, True),  # the kernel's own count says it has reported
    (9, 0, True, False),         # the count says nothing was reported
    (9, None, True, True),       # no count: a balloon device is there to take them
    (9, None, False, False),     # no count, no balloon device: nothing takes them
    (5, None, True, True),
])
def test_free_huge_blocks_handed_to_the_hypervisor_are_read_from_sys(tmp_path, order, reported_kib, balloon,
                                                                     expected):
    from labkit.cli._allocator import huge_blocks_reported

    assert huge_blocks_reported(_sys_tree(tmp_path, order, reported_kib, balloon)) is expected


def test_a_broken_sys_tree_means_no_reporting(tmp_path):
    from labkit.cli._allocator import huge_blocks_reported

    assert huge_blocks_reported(str(tmp_path / "absent")) is False
    params = tmp_path / "module" / "page_reporting" / "parameters"
    params.mkdir(parents=True)
    (params / "page_reporting_order").write_text("nine\n")
    assert huge_blocks_reported(str(tmp_path)) is False


def test_free_huge_page_memory_is_read_from_buddyinfo():
    from labkit.cli._allocator import free_huge_page_bytes

    text = ("Node 0, zone      DMA      0      0      0      0      0      0      0      0      1      1      3\n"
            "Node 0, zone   Normal   4358   3536    945   2228   4733   5387   1992   1002    271    218   1331\n")
    # orders 9 and 10 (2 and 4 MiB blocks): (1 + 218) x 2 MiB + (3 + 1331) x 4 MiB
    assert free_huge_page_bytes(text) == (1 + 218) * (2 << 20) + (3 + 1331) * (4 << 20)
    assert free_huge_page_bytes("") == 0


@pytest.mark.slow
def test_a_closed_pipe_ends_the_command_quietly(tmp_path):
    """``labkit process ... | head -1``: no "internal error" when the reader goes away."""
    import subprocess
    import sys

    from repo_paths import SAMPLE

    cmd = [sys.executable, "-m", "labkit", "process", str(SAMPLE / "table7_lab_export.txt"), "--config",
           str(SAMPLE / "table7_run.toml"), "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()  # the reader goes away after one line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) in (0, 141)
    assert "internal error" not in err and "Traceback" not in err
