"""Reduction: Darcy by hand, Table 7 against the lab's own k, stages and QC on the sample run."""
import csv
import warnings

import numpy as np
import pytest

from labkit import reduction
from labkit.config import ConfigError, RunConfig, load_config
from labkit.errors import ReductionError
from labkit.io import read_log
from labkit.runfolder.process import process_file
from labkit.units import Quantity as Q
from labkit.units import UnitsError
from repo_paths import ROOT

PSI = 6894.757293168361


@pytest.fixture(scope="module")
def synthetic(request):
    sample = ROOT / "sample_data"
    cfg = load_config(sample / "synthetic_run.toml")
    result, _ = process_file(sample / "synthetic_run.tsv.gz", config=cfg, write=False)
    return result


def table8():
    from importlib import resources

    path = resources.files("labkit") / "data" / "thesis_measured_api19d_maxprop1630.csv"
    with path.open() as fh:
        return {float(r["closure_stress_psi"]): r for r in csv.DictReader(fh)}


# ------------------------------------------------------------------ physics
def test_darcy_by_hand_table7_first_record():
    # k = Q mu L / (A dp): Q = 2.2 ml/min = 3.6667e-8 m^3/s, mu = 1 cP, L = 5 in = 0.127 m,
    # A = 1.80245e-4 m^2, dp = 0.50 mbar = 50 Pa -> 5.1674e-10 m^2 = 523.6 D
    k = reduction.darcy_permeability(Q(2.2, "ml/min"), Q(1.0, "cP"), Q(5.0, "inch"), Q(1.80245, "cm**2"),
                                     Q(0.50, "mbar"))
    assert k.to("darcy").magnitude == pytest.approx(523.6, abs=0.1)


def test_conductivity_table8_by_hand():
    # 564.2 D x 4.700 mm = 8,699 mD ft (thesis Table 8; exact product 8,699.9)
    kw = reduction.fracture_conductivity(Q(564.2, "darcy"), Q(4.700, "mm"))
    assert kw.magnitude == pytest.approx(8699.0, abs=1.0)


def test_net_stress_and_width():
    assert reduction.net_closure_stress(Q(50.8, "bar"), Q(29.4, "bar")).to("bar").magnitude == pytest.approx(21.4)
    assert reduction.pack_width(Q(31.8, "mm"), Q(27.1, "mm")).magnitude == pytest.approx(4.7)
    with pytest.raises(UnitsError, match="'zero_offset'"):
        reduction.pack_width(Q(31.8, "mm"), 27.1)


def test_dp_at_or_below_resolution_or_negative_gives_nan():
    dp = Q(np.array([0.5, 0.0, -0.1, 0.01, 0.011]), "kPa")
    k = reduction.darcy_permeability(Q(2.6, "ml/min"), Q(0.24, "cP"), Q(5, "inch"), Q(1.8, "cm**2"), dp,
                                     resolution=Q(0.01, "kPa")).magnitude
    assert np.isfinite(k[0]) and np.isfinite(k[4])
    assert np.isnan(k[1]) and np.isnan(k[2]) and np.isnan(k[3])
    assert not np.isinf(k).any() and (k[np.isfinite(k)] > 0).all()


# ------------------------------------------------------------ Table 7 sample
def test_table7_reproduces_lab_permeability(sample_dir):
    """Our k against the lab's printed k column, same viscosity convention (ISO table).

    Tolerance 5 % per record: the export rounds Q to 0.1 ml/min (2.2 +/- 0.05: +/- 2.3 %)
    and dp to 0.01 mbar (0.47 +/- 0.005: +/- 1.1 %), and the lab's viscosity convention
    at 21.4 degC is not printed (the ISO table gives 0.9945 cP; 1.0 cP would be +0.6 %).
    The systematic part, the median ratio, must be within 3 %.
    """
    cfg = load_config(sample_dir / "table7_run.toml")
    result, _ = process_file(sample_dir / "table7_lab_export.txt", config=cfg, write=False)
    recs = result.records
    ratio = recs["permeability"].values / recs["permeability_lab"].values
    assert np.all(np.abs(ratio - 1) < 0.05)
    assert abs(np.median(ratio) - 1) < 0.03
    # logged A column against width x flow width (38.35 mm)
    assert any(c["check"] == "flow_area" and c["status"] == "pass" for c in result.qc["checks"])
    assert result.metadata["viscosity_method"] == "iso-table"


def test_table7_with_reference_viscosity_reads_lower(sample_dir):
    # the ISO table reads ~2.7 % above the reference at 21.4 degC, so does k
    cfg = load_config(sample_dir / "table7_run.toml")
    iso, _ = process_file(sample_dir / "table7_lab_export.txt", config=cfg, write=False)
    ref, _ = process_file(sample_dir / "table7_lab_export.txt", config=cfg, viscosity_method="reference-grid",
                          write=False)
    r = ref.stages["permeability_D"].iloc[0] / iso.stages["permeability_D"].iloc[0]
    assert 0.96 < r < 0.985


# ---------------------------------------------------------- synthetic run
def test_synthetic_run_stage_detection(synthetic):
    st = synthetic.stages
    assert list(st["kind"]) == ["conditioning"] + ["test"] * 5
    np.testing.assert_allclose(st["closure_stress_psi"], [290, 2000, 4000, 6000, 8000, 10000], atol=3)
    np.testing.assert_allclose(st["hold_hours"].iloc[1:], 50.0, atol=0.1)
    assert st["n_records"].iloc[1:].min() > 17000
    ramps = [s for s in synthetic.qc["segments"] if s["kind"] == "ramp"]
    assert len(ramps) == 5


def test_synthetic_run_matches_table8(synthetic):
    # the generator's targets are Table 8; the window means must come back within 0.5 %
    ref = table8()
    st = synthetic.stages.set_index("stage")
    for stage, stress in zip([1, 3, 4, 5, 6], [290.0, 4000.0, 6000.0, 8000.0, 10000.0]):
        row = ref[stress]
        tol = 0.015 if stage == 1 else 0.005  # the 2 h conditioning hold still settles (+1 % transient)
        assert st.loc[stage, "permeability_D"] == pytest.approx(float(row["permeability_D"]), rel=tol)
        assert st.loc[stage, "width_mm"] == pytest.approx(float(row["width_mm"]), rel=0.005)
        assert st.loc[stage, "conductivity_mDft"] == pytest.approx(float(row["conductivity_mDft"]), rel=tol + 0.002)


def test_synthetic_multirate_fit(synthetic):
    st = synthetic.stages
    test = st[st["kind"] == "test"]
    # the base 2.6 ml/min plus the four end-of-hold rates (2, 4, 6, 8 ml/min)
    assert (test["multirate_n_rates"] == 5).all()
    np.testing.assert_allclose(test["multirate_permeability_D"], test["permeability_D"], rtol=0.01)
    assert (test["multirate_r2"] > 0.99).all()
    assert (test["multirate_intercept_fraction"].abs() < 0.05).all()


def test_synthetic_qc_passes(synthetic):
    status = {c["check"]: c["status"] for c in synthetic.qc["checks"]}
    for check in ("ramp_rate", "hold_duration", "temperature", "pore_pressure", "width_sensors",
                  "differential_pressure"):
        assert status[check] == "pass", check
    assert synthetic.qc["counts"]["warning"] == 0


def test_multirate_fit_recovers_slope_and_intercept():
    q = np.repeat([1.0, 2.0, 3.0, 4.0], 20)
    dp = 5.0 + 10.0 * q + np.random.default_rng(0).normal(0, 0.01, q.size)
    fit = reduction.multirate_fit(q, dp)
    assert fit["n_rates"] == 4 and fit["slope"] == pytest.approx(10.0, rel=1e-3)
    assert fit["intercept"] == pytest.approx(5.0, abs=0.02) and fit["r2"] > 0.999
    assert reduction.multirate_fit(np.full(50, 2.6), np.full(50, 1.0)) is None


# ----------------------------------------------------------------- QC paths
def make_log(write, *, ramp_rate_psi_min=100.0, back_psi=400.0, temp_spike=False, width_gap_mm=0.0,
             dp_mbar=0.2, hold_h=3.0):
    """A small 2-hold log written as a lab export, for the QC checks."""
    dt = 30.0
    t_ramp = 2000.0 / ramp_rate_psi_min * 60
    total = 2 * hold_h * 3600 + t_ramp
    t = np.arange(0, total, dt)
    stress = np.where(t < hold_h * 3600, 2000.0,
                      np.where(t < hold_h * 3600 + t_ramp, 2000.0 + (t - hold_h * 3600) * ramp_rate_psi_min / 60,
                               4000.0))
    temp = np.full(t.size, 121.1)
    if temp_spike:
        temp[(t > 3600) & (t < 3900)] = 123.0
    lines = ["time [s]\tPc [psi]\tPp [psi]\twf1 [mm]\twf2 [mm]\tQ [ml/min]\tdp [mbar]\tT [°C]"]
    for ti, si, Ti in zip(t, stress, temp):
        lines.append(f"{ti:.0f}\t{si + back_psi:.1f}\t{back_psi:.1f}\t4.6\t{4.6 + width_gap_mm:.3f}\t2.6\t{dp_mbar}\t{Ti}")
    return write("qc.tsv", "\n".join(lines) + "\n")


def run_qc(path, **overrides):
    cfg = RunConfig.from_dict({"qc": {"hold_duration": "3 h", "hold_duration_tolerance": "0.2 h", **overrides}})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result, _ = process_file(path, config=cfg, write=False)
    return result


def checks_of(result):
    return {c["check"]: c["status"] for c in result.qc["checks"]}


def test_qc_clean_log_passes(write):
    res = run_qc(make_log(write))
    st = checks_of(res)
    assert st["ramp_rate"] == "pass" and st["hold_duration"] == "pass" and st["pore_pressure"] == "pass"
    assert len(res.stages) == 2


def test_qc_ramp_too_fast(write):
    res = run_qc(make_log(write, ramp_rate_psi_min=150.0))
    assert checks_of(res)["ramp_rate"] == "fail"
    f = next(f for f in res.qc["findings"] if f["check"] == "ramp_rate")
    assert f["value"] == pytest.approx(150.0, rel=0.02) and "expected 100 psi/min" in f["message"]


def test_qc_back_pressure_out_of_range(write):
    res = run_qc(make_log(write, back_psi=250.0))
    f = next(f for f in res.qc["findings"] if f["check"] == "pore_pressure")
    assert "300-500 psi" in f["message"] and f["first_line"] == 2
    assert (res.records["qc_flags"].values & reduction.FLAGS["pore_pressure_out_of_range"]).all()


def test_qc_temperature_excursion(write):
    res = run_qc(make_log(write, temp_spike=True))
    f = next(f for f in res.qc["findings"] if f["check"] == "temperature")
    assert f["stage"] == 1 and f["records"] == 9


def test_qc_width_sensors_disagree(write):
    res = run_qc(make_log(write, width_gap_mm=0.3))
    assert checks_of(res)["width_sensors"] == "fail"


def test_qc_dp_below_resolution_gives_missing_permeability(write):
    res = run_qc(make_log(write, dp_mbar=0.005))
    assert checks_of(res)["differential_pressure"] == "fail"
    assert np.isnan(res.records["permeability"].values).all()
    assert np.isnan(res.stages["permeability_D"]).all()


def test_qc_hold_duration(write):
    res = run_qc(make_log(write, hold_h=2.0))
    assert checks_of(res)["hold_duration"] == "fail"


def test_missing_channels_are_named(write):
    path = write("nowidth.tsv", "time [s]\tPc [psi]\tPp [psi]\tQ [ml/min]\tdp [mbar]\n0\t2400\t400\t2.6\t0.2\n")
    with pytest.raises(ReductionError, match="missing channels: .*temperature.*") as info:
        process_file(path, write=False)
    msg = str(info.value)
    assert "width_1 or width_2" in msg or "width" in msg
    assert "found: closure_pressure, differential_pressure, flow_rate, pore_pressure" in msg


def test_stage_boundaries_only_needs_no_viscosity(write):
    path = write("stress.tsv", "time [s]\tPc [psi]\tPp [psi]\n" + "".join(f"{i * 60}\t2400\t400\n" for i in range(60)))
    ds, meta = read_log(path)
    res = reduction.reduce_run(ds, meta, RunConfig.from_dict({}), outputs=("stage_boundaries",))
    assert res.metadata["steps"] == ["closure_stress"]
    assert res.qc["segments"][0]["kind"] == "hold"


def test_measured_channels_win(write):
    # a logged net stress and logged widths are used as they are; nothing is recomputed
    path = write("m.tsv", "time [s]\tClosure Stress [psi]\twf1 [mm]\twf2 [mm]\tQ [ml/min]\tdp [mbar]\tT [°C]\n"
                 + "".join(f"{i * 60}\t2000\t4.6\t4.6\t2.6\t0.2\t121\n" for i in range(60)))
    ds, meta = read_log(path)
    _, ctx = reduction.reduce_records(ds, RunConfig.from_dict({}))
    assert "closure_stress" not in ctx["steps"] and "width_1" not in ctx["steps"]
    assert {"width", "pack_width", "viscosity", "permeability"} <= set(ctx["steps"])


def test_core_compression_correction(write):
    path = write("c.tsv", "time [s]\tClosure Stress [psi]\twf1 [mm]\twf2 [mm]\tQ [ml/min]\tdp [mbar]\tT [°C]\n"
                 + "".join(f"{i * 60}\t10000\t4.0\t4.0\t2.6\t0.2\t121\n" for i in range(60)))
    ds, _ = read_log(path)
    cfg = RunConfig.from_dict({"cores": {"compression_correction": True, "thickness": "10 mm",
                                         "youngs_modulus": "20000 MPa"}})
    out, _ = reduction.reduce_records(ds, cfg)
    # 2 t sigma / E = 2 * 10 mm * 68.95 MPa / 20000 MPa = 0.06895 mm
    assert out["pack_width"].values[0] * 1e3 == pytest.approx(4.0 + 0.068948, abs=1e-5)


def test_config_errors_name_the_field(write):
    with pytest.raises(ConfigError, match="cell.flow_width"):
        load_config(write("bad.toml", 'cell = { flow_width = "wide" }\n'))
    with pytest.raises(ConfigError, match="fluid.viscosity_method"):
        load_config(write("bad2.toml", '[fluid]\nviscosity_method = "guess"\n'))
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(write("bad3.toml", "[cell\n"))
    with pytest.raises(ConfigError, match="colour"):
        load_config(write("bad4.toml", "[cell]\ncolour = 'red'\n"))


def test_example_config_lists_exactly_the_defaults():
    example = ROOT / "schemas" / "run_config.example.toml"
    cfg = load_config(example)
    assert cfg.to_dict() == RunConfig.from_dict({}).to_dict()
    assert cfg.si("cell", "flow_width") == pytest.approx(0.0381)


def test_flow_level_labels_find_the_levels_in_any_order():
    from labkit.reduction.levels import flow_level_labels

    rng = np.random.default_rng(7)
    true = np.repeat([0, 1, 2, 3], [30, 40, 50, 3])  # the last level has too few records: dropped
    q = np.array([2.0, 4.0, 6.0, 8.0])[true] * (1 + 0.002 * rng.standard_normal(true.size))
    order = rng.permutation(true.size)
    q, true = q[order], true[order]
    q[:2] = [np.nan, -1.0]  # no level
    labels, n = flow_level_labels(q, gap_percent=5.0, min_records=5)
    assert n == 3
    assert (labels[:2] == -1).all() and (labels[true == 3] == -1).all()
    keep = (true < 3) & (np.arange(q.size) >= 2)
    assert (labels[keep] == true[keep]).all()
    fit = reduction.multirate_fit(q, 100.0 * np.where(np.isfinite(q), q, 1.0), min_records_per_rate=5)
    assert fit["n_rates"] == 3 and fit["slope"] == pytest.approx(100.0, rel=1e-12)
    np.testing.assert_allclose(fit["levels"], [2.0, 4.0, 6.0], rtol=2e-3)


@pytest.mark.parametrize("log,config", [("synthetic_run.tsv.gz", "synthetic_run.toml"),
                                        ("multirate_holds.tsv", "multirate_holds.toml")])
def test_holds_summarised_in_threads_give_the_serial_tables(sample_dir, log, config):
    """Holds summarised through a thread pool (reduce_run's ``executor``) give the same stage table,
    findings and qc.json sections (uncertainty budgets, Forchheimer fits) in hold order as one hold
    after another (no executor)."""
    import json
    from concurrent.futures import ThreadPoolExecutor

    class CountingPool(ThreadPoolExecutor):
        submitted = 0

        def submit(self, *args, **kwargs):
            CountingPool.submitted += 1
            return super().submit(*args, **kwargs)

    cfg = load_config(sample_dir / config)
    with CountingPool(4) as pool:
        threaded = reduction.reduce_run(*read_log(sample_dir / log), cfg, executor=pool)
    serial = reduction.reduce_run(*read_log(sample_dir / log), cfg)
    # the record checks and every hold after the first went to the pool
    assert CountingPool.submitted == len(serial.stages) > 2
    assert threaded.stages.equals(serial.stages)
    assert json.dumps(threaded.qc, default=str, sort_keys=False) == json.dumps(serial.qc, default=str, sort_keys=False)
    assert [s["stage"] for s in threaded.qc["forchheimer"]] == list(range(1, len(threaded.stages) + 1))


@pytest.mark.parametrize("log,config", [("synthetic_run.tsv.gz", "synthetic_run.toml"),
                                        ("multirate_holds.tsv", "multirate_holds.toml")])
def test_record_checks_in_their_own_thread_give_the_serial_outputs(sample_dir, log, config, tmp_path):
    """The record checks in a one-thread pool (reduce_run's ``checks_executor``) while the holds are
    summarised in the calling thread: the pool gets the checks alone, and the records (qc_flags
    included), the stage table and qc.json are those of the serial run, as is records.nc."""
    import json
    from concurrent.futures import ThreadPoolExecutor

    from labkit.io import BackgroundNetcdf

    calls = []

    class CountingPool(ThreadPoolExecutor):
        def submit(self, fn, *args, **kwargs):
            calls.append(fn.__name__)
            return super().submit(fn, *args, **kwargs)

    cfg = load_config(sample_dir / config)
    files = {}
    for name, pool in (("threaded", CountingPool(1)), ("serial", None)):
        writer = BackgroundNetcdf(tmp_path / f"{name}.nc")
        ds, meta = read_log(sample_dir / log)
        try:
            files[name] = reduction.reduce_run(ds, meta, cfg, records_writer=writer, checks_executor=pool)
        finally:
            if pool is not None:
                pool.shutdown()
        writer.finish(files[name].records)
    threaded, serial = files["threaded"], files["serial"]
    assert calls == ["_final_records"]
    assert threaded.stages.equals(serial.stages)
    assert json.dumps(threaded.qc, default=str) == json.dumps(serial.qc, default=str)
    assert threaded.records.identical(serial.records)
    assert (tmp_path / "threaded.nc").read_bytes() == (tmp_path / "serial.nc").read_bytes()


def test_process_file_summarises_the_holds_of_a_large_log_in_a_thread_pool(sample_dir, monkeypatch):
    """``process_file`` hands reduce_run a thread pool for logs of at least
    THREADED_SUMMARY_MIN_RECORDS records on a machine of three or more cores; on two cores (the
    second is the records.nc writer's) a one-thread pool for the record checks alone; for smaller
    logs none."""
    from concurrent.futures import ThreadPoolExecutor

    import labkit.runfolder.process as process

    real, handed = reduction.reduce_run, []

    def spy(*args, executor=None, checks_executor=None, **kwargs):
        handed.append((executor, checks_executor))
        return real(*args, executor=executor, checks_executor=checks_executor, **kwargs)

    monkeypatch.setattr(reduction, "reduce_run", spy)
    log, config = sample_dir / "multirate_holds.tsv", sample_dir / "multirate_holds.toml"
    for cores, threshold in ((4, 10**12), (4, 0), (2, 0), (2, 10**12), (1, 0)):
        monkeypatch.setattr("os.cpu_count", lambda n=cores: n)
        monkeypatch.setattr(process, "THREADED_SUMMARY_MIN_RECORDS", threshold)
        process_file(log, config=config, write=False)
    assert handed[0] == (None, None) and handed[3] == (None, None) and handed[4] == (None, None)
    holds, checks = handed[1]
    assert isinstance(holds, ThreadPoolExecutor) and checks is None and holds._shutdown
    holds, checks = handed[2]
    assert holds is None and isinstance(checks, ThreadPoolExecutor) and checks._max_workers == 1
    assert checks._shutdown  # shut down once the run is reduced


@pytest.mark.parametrize("n", [2, 3, 7, 1001, 65_537])
@pytest.mark.parametrize("scale", [1e-12, 1.0, 3e5, 1e150])
def test_window_mean_and_std_are_numpys_to_the_last_bit(n, scale):
    """The window statistics take the sum once and reuse it: the same mean and sample std as
    ``x.mean()`` and ``x.std(ddof=1)``, bit for bit; a NaN or an infinity in the window falls back
    to the finite values."""
    from labkit.reduction.summary import _nan_stats

    x = np.random.default_rng(n).normal(5.0, 2.0, n) * scale
    assert _nan_stats(x) == (float(x.mean()), float(x.std(ddof=1)), n)
    y = np.append(x, [np.nan, np.inf])
    assert _nan_stats(y) == (float(x.mean()), float(x.std(ddof=1)), n)
