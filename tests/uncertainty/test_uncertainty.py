"""GUM uncertainty per stage: a hand-computed budget, the width term, units invariance, Monte Carlo."""

import numpy as np
import pytest

from labkit.config import RunConfig, load_config
from labkit.errors import ConfigError
from labkit.runfolder.process import process_file
from labkit.reduction.uncertainty_columns import augment_stages
from labkit.uncertainty import effective_sample_size, read_specs, type_a
from labkit.reduction.trend import conductivity_trend, stabilisation

from repo_paths import ROOT
SAMPLES = ROOT / "sample_data"
DARCY = 9.869233e-13
MD_FT = 9.869233e-16 * 0.3048


def _run(log, cfg, method=None):
    res, _ = process_file(log, config=cfg, write=False)
    return res, augment_stages(res.records, res.stages, cfg, method=method)


@pytest.fixture(scope="module")
def table7():
    cfg = load_config(SAMPLES / "table7_run.toml")
    return cfg, *_run(SAMPLES / "table7_lab_export.txt", cfg)


def _table7_columns():
    """dp [mbar] and T [degC] of the 19 records, read from the file without labkit."""
    lines = (SAMPLES / "table7_lab_export.txt").read_text(encoding="utf-8").splitlines()
    rows = [ln.split("\t") for ln in lines[1:] if ln.strip()]
    return np.array([float(r[11]) for r in rows]), np.array([float(r[12]) for r in rows])


def test_hand_computed_budget_for_the_table7_stage(table7):
    """Every sensitivity coefficient written out for k = Q mu L / (w W dp) at the Table 7 stage."""
    from labkit.fluids import METHOD_STANDARD_UNCERTAINTY

    cfg, res, (stages, qc, _checks) = table7
    dp_mbar, t_c = _table7_columns()
    assert stages["n_records"].iloc[0] == dp_mbar.size == 19
    # inputs (SI): Q = 2.2 ml/min, L = 5 in, W = 38.35 mm (table7_run.toml), w = 4.7 mm (wf1 = wf2)
    q, length, flow_w, w = 2.2e-6 / 60, 5 * 0.0254, 38.35e-3, 4.7e-3
    dp = dp_mbar * 100.0
    # ISO 13503-5 Table C.1 (labkit/data): 70 degF 0.9780 cP... interpolated in degF per record
    tab = np.loadtxt(ROOT / "labkit" / "data" / "kcl2_viscosity_iso13503-5_tableC1.csv", delimiter=",", skiprows=1)
    t_f = t_c * 1.8 + 32
    mu = np.interp(t_f, tab[:, 0], tab[:, 2]) * 1e-3
    k_i = q * mu * length / (w * flow_w * dp)
    k = k_i.mean()
    dp_bar, mu_bar, t_bar = dp.mean(), mu.mean(), t_c.mean()
    # the mean temperature (70.55 degF) lies in the 70-71 degF row pair of the table
    assert 70 < t_bar * 1.8 + 32 < 71
    # dmu/dT of every record: central difference over +-0.05 K of the table's interpolation [Pa s / K]
    h = 0.05
    dmu_dt = (np.interp(t_f + 1.8 * h, tab[:, 0], tab[:, 2]) - np.interp(t_f - 1.8 * h, tab[:, 0], tab[:, 2])) \
        * 1e-3 / (2 * h)
    # Type A: s(k_i) / sqrt(n_eff), n_eff = n (1 - r1) / (1 + r1), nu = n_eff - 1
    d = k_i - k
    r1 = np.dot(d[:-1], d[1:]) / np.dot(d, d)
    n_eff = 19 * (1 - r1) / (1 + r1) if r1 > 0 else 19
    u_a = k_i.std(ddof=1) / np.sqrt(n_eff)
    # sensitivity coefficient c_i and standard uncertainty u(x_i) (defaults of the schema, three digits of:
    # pump +-1 % / sqrt(3); no dp % of reading; the dp offset: 1 Pa resolution / sqrt(12), +-0.1 % of the
    # 1 kPa span / sqrt(3) and a +-0.5 Pa zero drift / sqrt(3) in quadrature; LVDT +-6.25 um and
    # zeroing +-15 um / sqrt(3) in quadrature, +-0.01 in and +-0.005 in / sqrt(3), Pt100 0.8 K / sqrt(3)): a gain gives
    # c x = +-k; a zero offset the mean over the records of dk_i/dx
    c = {
        "flow_rate": (k / q, 0.00577 * q),
        "flow_rate_offset": (np.mean(k_i / q), 0.0),
        "differential_pressure": (-k / dp_bar, 0.0 * dp_bar),
        "differential_pressure_offset": (-np.mean(k_i / dp), np.sqrt(0.289**2 + (0.000577 * 1000.0) ** 2 + 0.289**2)),
        "pack_width": (-k / w, 9.38e-6),
        "port_spacing": (k / length, 0.00577 * 0.0254),
        "flow_width": (-k / flow_w, 0.00289 * 0.0254),
        # iso-table: the method registry's stated u (its derivation: labkit.fluids.registry)
        "viscosity_method": (k / mu_bar, METHOD_STANDARD_UNCERTAINTY["iso-table"] * mu_bar),
        "temperature": (np.mean(k_i * dmu_dt / mu), 0.462),
        "scatter_type_a": (1.0, u_a),
    }
    var = {name: (ci * ui) ** 2 for name, (ci, ui) in c.items()}
    u_k = np.sqrt(sum(var.values()))
    nu_eff = u_k**4 / (u_a**4 / (n_eff - 1))  # Welch-Satterthwaite: only the Type A term has finite nu
    got = qc["uncertainty"]["stages"][0]["permeability"]
    assert got["value"] == pytest.approx(k / DARCY, rel=1e-9)
    assert got["u"] == pytest.approx(u_k / DARCY, rel=1e-6)
    assert got["dof"] == pytest.approx(nu_eff, rel=1e-6)
    assert stages["permeability_D_u"].iloc[0] == pytest.approx(u_k / DARCY, rel=1e-6)
    assert stages["permeability_D_dof"].iloc[0] == pytest.approx(nu_eff, rel=1e-6)
    from scipy.stats import t as t_dist  # the reference quantile; labkit's own avoids scipy.stats

    assert stages["permeability_D_U95"].iloc[0] == pytest.approx(t_dist.ppf(0.975, nu_eff) * u_k / DARCY, rel=1e-6)
    shares = {b["input"]: b["share_percent"] for b in got["budget"]}
    assert set(shares) == set(var)
    for name, v in var.items():
        assert shares[name] == pytest.approx(100 * v / u_k**2, rel=1e-5, abs=1e-9), name
    assert sum(shares.values()) == pytest.approx(100.0)


def test_width_term_absent_from_conductivity(table7):
    cfg, res, (stages, qc, _c) = table7
    budget = qc["uncertainty"]["stages"][0]
    assert "pack_width" not in {b["input"] for b in budget["conductivity"]["budget"]}
    assert "pack_width" in {b["input"] for b in budget["permeability"]["budget"]}
    wide = RunConfig.from_dict({**cfg.to_dict(), "uncertainty": {"pack_width_absolute": "0.5 mm"}})
    st2, _qc2, _ = augment_stages(res.records, res.stages, wide)
    assert st2["conductivity_mDft_u"].iloc[0] == pytest.approx(stages["conductivity_mDft_u"].iloc[0], rel=1e-12)
    # the width term of k: (k / w) u(w); its variance grows by (k / w)^2 (0.5^2 - 0.00938^2) mm^2
    k, w = stages["permeability_D"].iloc[0], 4.7
    grown = st2["permeability_D_u"].iloc[0] ** 2 - stages["permeability_D_u"].iloc[0] ** 2
    assert grown == pytest.approx((k / w) ** 2 * (0.5**2 - 0.00938**2), rel=1e-3)
    assert st2["width_mm_u"].iloc[0] == pytest.approx(0.5, rel=1e-6)  # the width sensors are constant: Type A 0


def _write_log(path, units):
    """The Table 7 records re-expressed in bar/mm/degC or psi/in/degF (exact factors)."""
    lines = (SAMPLES / "table7_lab_export.txt").read_text(encoding="utf-8").splitlines()
    rows = [ln.split("\t") for ln in lines[1:] if ln.strip()]
    if units == "bar":
        head = "Elapsed Time [hh:mm:ss]\tPc [bar]\tPp [bar]\twf1 [mm]\twf2 [mm]\tQ [ml/min]\tdp [mbar]\tT [°C]"
        conv = (lambda b: b, lambda mm: mm, lambda mbar: mbar, lambda c: c)
    else:
        psi = 0.0689475729316836  # bar per psi
        head = "Elapsed Time [hh:mm:ss]\tPc [psi]\tPp [psi]\twf1 [in]\twf2 [in]\tQ [ml/min]\tdp [psi]\tT [°F]"
        conv = (lambda b: b / psi, lambda mm: mm / 25.4, lambda mbar: mbar / 1000 / psi, lambda c: c * 1.8 + 32)
    out = [head]
    for r in rows:
        p, ln, d, t = conv
        out.append("\t".join([r[0], f"{p(float(r[1])):.12g}", f"{p(float(r[2])):.12g}", f"{ln(float(r[6])):.12g}",
                              f"{ln(float(r[7])):.12g}", r[10], f"{d(float(r[11])):.12g}", f"{t(float(r[12])):.12g}"]))
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path


def test_units_invariance_psi_in_vs_bar_mm(tmp_path):
    base = {"cell": {"port_spacing": "5.0 in"}, "fluid": {"viscosity_method": "iso-table"},
            "stages": {"min_hold": "1 min"}, "averaging": {"skip_start": "0 h"}}
    metric = RunConfig.from_dict({**base, "cell": {"flow_width": "38.35 mm", "port_spacing": "127 mm"},
                                  "uncertainty": {"differential_pressure_absolute": "0.0005 kPa",
                                                  "pack_width_absolute": "0.01 mm", "temperature_absolute": "0.5 K",
                                                  "port_spacing_absolute": "0.254 mm",
                                                  "flow_width_absolute": "0.127 mm"}})
    field = RunConfig.from_dict({**base, "cell": {"flow_width": f"{38.35 / 25.4!r} in", "port_spacing": "5 in"},
                                 "uncertainty": {"differential_pressure_absolute": f"{0.5 / 6894.757293168361!r} psi",
                                                 "pack_width_absolute": f"{0.01 / 25.4!r} in",
                                                 "temperature_absolute": "0.9 degF", "port_spacing_absolute": "0.01 in",
                                                 "flow_width_absolute": "0.005 in"}})
    _, (a, _qa, _) = _run(_write_log(tmp_path / "bar.txt", "bar"), metric)
    _, (b, _qb, _) = _run(_write_log(tmp_path / "psi.txt", "psi"), field)
    for col in ("permeability_D", "width_mm", "conductivity_mDft"):
        rel_a = a[f"{col}_u"].iloc[0] / a[col].iloc[0]
        rel_b = b[f"{col}_u"].iloc[0] / b[col].iloc[0]
        assert rel_a > 0
        assert rel_b == pytest.approx(rel_a, rel=1e-6), col


@pytest.mark.parametrize("log, config", [
    ("table7_lab_export.txt", "table7_run.toml"),
    ("multirate_holds.tsv", "multirate_holds.toml"),
    pytest.param("synthetic_run.tsv.gz", "synthetic_run.toml", marks=pytest.mark.slow),  # 90k records
])
def test_linear_and_monte_carlo_agree_within_5_percent(log, config):
    cfg = load_config(SAMPLES / config)
    res, _ = process_file(SAMPLES / log, config=cfg, write=False)
    lin, _q1, _ = augment_stages(res.records, res.stages, cfg, method="linear")
    mc, qmc, _ = augment_stages(res.records, res.stages, cfg, method="monte-carlo")
    assert len(lin) > 0
    for col in ("permeability_D_u", "width_mm_u", "conductivity_mDft_u"):
        assert np.all(np.isfinite(lin[col]))
        np.testing.assert_allclose(mc[col], lin[col], rtol=0.05, err_msg=col)
    first = qmc["uncertainty"]["stages"][0]["permeability"]
    assert first["method"] == "monte-carlo"
    lo, hi = first["interval_95"]
    assert lo < first["value"] < hi
    assert first["U95"] == pytest.approx((hi - lo) / 2)


def test_effective_sample_size_of_ar1_and_white_noise():
    rng = np.random.default_rng(5)
    white = rng.standard_normal(20000)
    n_eff, r1 = effective_sample_size(white)
    assert abs(r1) < 0.03 and n_eff == pytest.approx(20000, rel=0.07)
    phi = 0.8
    x = np.empty(20000)
    x[0] = 0.0
    e = rng.standard_normal(20000)
    for i in range(1, x.size):
        x[i] = phi * x[i - 1] + e[i]
    n_eff, r1 = effective_sample_size(x)
    assert r1 == pytest.approx(phi, abs=0.02)
    assert n_eff == pytest.approx(20000 * (1 - phi) / (1 + phi), rel=0.1)
    mean, u, n, n_eff2, _ = type_a(np.array([1.0, np.nan, 3.0]))
    assert (mean, n) == (2.0, 2) and u == pytest.approx(np.sqrt(2) / np.sqrt(2))


def test_conductivity_trend_and_stabilisation_check():
    rng = np.random.default_rng(8)
    t = np.arange(0, 20 * 3600, 60.0)
    kw = 1000.0 * (1 - 0.01 * t / 3600) + rng.normal(0, 0.5, t.size)  # -1 %/h of the start value
    trend, u, n = conductivity_trend(t, kw)
    expected = 100 * (-10.0) / kw.mean()  # slope -10 per h over the mean
    assert abs(trend - expected) < 3 * u and u < 0.01
    fail = stabilisation(t, kw, t[-1], limit=0.5, window_h=10)
    assert fail["status"] == "fail" and "> 0.5 %/h" in fail["detail"]
    flat = stabilisation(t, 1000 + rng.normal(0, 0.5, t.size), t[-1], limit=0.5, window_h=10)
    assert flat["status"] == "pass"
    short = stabilisation(t[:300], kw[:300], t[299], window_h=10)
    assert short["status"] == "skipped" and "shorter than the 10 h" in short["detail"]


def test_specs_defaults_and_errors():
    from labkit.uncertainty import Specs

    assert read_specs(RunConfig.from_dict({})) == Specs()
    s = read_specs(RunConfig.from_dict({"uncertainty": {"temperature_absolute": "0.9 degF",
                                                        "flow_rate_absolute": 0.01, "viscosity_percent": 2.0}}))
    assert s.temperature_abs == pytest.approx(0.5)
    assert s.flow_rate_abs == pytest.approx(0.01e-6 / 60)
    assert s.viscosity_rel == pytest.approx(0.02)
    with pytest.raises(ConfigError, match="uncertainty.pack_width_absolute"):
        read_specs(RunConfig.from_dict({"uncertainty": {"pack_width_absolute": "3 kPa"}}))
    with pytest.raises(ConfigError, match="uncertainty.method"):
        RunConfig.from_dict({"uncertainty": {"method": "guess"}})


def test_off_skips_propagation_but_keeps_beta_and_trend(table7):
    cfg, res, _ = table7
    st, qc, checks = augment_stages(res.records, res.stages, cfg, method="off")
    assert np.isnan(st["permeability_D_u"].iloc[0])
    assert np.isfinite(st["conductivity_trend_percent_per_h"].iloc[0])
    assert {c["check"] for c in checks} == {"non_darcy", "hold_stabilisation"}
    assert all(c["status"] == "skipped" for c in checks)


def test_process_writes_the_columns_budget_and_checks(tmp_path, cli):
    """labkit process: stages.csv gains the contract columns, qc.json a per-stage budget and the two checks."""
    import json

    import pandas as pd

    from labkit.reduction.uncertainty_columns import UNCERTAINTY_COLUMNS

    out = tmp_path / "run"
    cli("process", SAMPLES / "multirate_holds.tsv", "--config", SAMPLES / "multirate_holds.toml", "--out", out,
        "--quiet", "--uncertainty", "monte-carlo", check=True)
    stages = pd.read_csv(out / "stages.csv")
    for col in UNCERTAINTY_COLUMNS:
        assert col in stages.columns, col
    for col in ("permeability_D", "width_mm", "conductivity_mDft"):
        assert f"{col}_dof" in stages.columns
    qc = json.loads((out / "qc.json").read_text())
    assert qc["uncertainty"]["method"] == "monte-carlo"
    budget = qc["uncertainty"]["stages"][0]["permeability"]["budget"]
    assert sum(b["share_percent"] for b in budget) == pytest.approx(100.0)
    checks = {c["check"]: c for c in qc["checks"]}
    assert checks["non_darcy"]["status"] == "fail" and "0.11" in checks["non_darcy"]["detail"]
    assert checks["hold_stabilisation"]["status"] == "skipped"
    assert any(f["check"] == "non_darcy" and f["severity"] == "info" and f["stage"] == 1 for f in qc["findings"])
    import jsonschema

    from labkit.config import load_schema

    jsonschema.validate(qc, load_schema("qc.schema.json"))


def test_bundled_run_stabilises_and_is_darcy():
    """The SYNTHETIC 90k-record run: flat holds pass hold_stabilisation, pure Darcy flow passes non_darcy."""
    cfg = load_config(SAMPLES / "synthetic_run.toml")
    res, _ = process_file(SAMPLES / "synthetic_run.tsv.gz", config=cfg, write=False)
    checks = {c["check"]: c for c in res.qc["checks"]}
    assert checks["hold_stabilisation"]["status"] == "pass" and "%/h" in checks["hold_stabilisation"]["detail"]
    assert checks["non_darcy"]["status"] == "pass"
    st = res.stages[res.stages["kind"] == "test"]
    # the generator's dp is pure Darcy: beta is within 3 u of zero on every test hold
    assert np.all(np.abs(st["beta_per_m"]) <= 3 * st["beta_per_m_u"])
    # and the Darcy intercept agrees with the stage mean within their combined uncertainty
    diff = np.abs(st["darcy_permeability_D"] - st["permeability_D"])
    assert np.all(diff <= 2 * np.hypot(st["permeability_D_u"], st["darcy_permeability_D_u"]))


@pytest.mark.slow
def test_dashboard_explorer_shows_error_bars_and_the_budget(tmp_path, monkeypatch):
    import json

    from streamlit.testing.v1 import AppTest

    monkeypatch.setenv("LABKIT_DATA", str(tmp_path / "data"))
    at = AppTest.from_file(str(ROOT / "app" / "streamlit_app.py"), default_timeout=120)
    at.run()
    next(b for b in at.button if b.label == "Load the bundled sample run").click().run()
    next(b for b in at.button if b.label == "Process run").click().run()
    at.session_state["view"] = "Against closure stress"  # the explorer's tab with the error bars
    at.switch_page("views/explorer.py").run()
    assert not at.exception and not at.error
    chart = next(c for c in at.get("plotly_chart") if c.key == "uncertainty_chart")
    traces = json.loads(chart.proto.spec)["data"]
    import base64

    def arr(a):  # plotly writes numpy arrays as base64 ("bdata")
        return np.frombuffer(base64.b64decode(a["bdata"]), dtype=a["dtype"]) if isinstance(a, dict) else np.array(a)

    bars = [arr(t["error_y"]["array"]) for t in traces
            if t.get("error_y") and "Darcy" not in t.get("name", "") and t["error_y"].get("array") is not None]
    # every one of the 6 stages has its bar (the conditioning stage drawn apart)
    finite = np.concatenate([b[np.isfinite(b)] for b in bars])
    assert finite.size >= 6 and np.all(finite > 0)
    def column(frame, start):
        return next(c for c in frame.columns if str(c).startswith(start))

    at.toggle(key="budget_table_all").set_value(True).run()  # every input's share (compact first)
    budget = next(d for d in at.dataframe if any(str(c).startswith("Δp") for c in d.value.columns)).value
    assert len(budget) == 18  # 6 stages x (k, w, k·w)
    kwf = budget[budget[column(budget, "quantity") if any(str(c).startswith("quantity") for c in budget.columns)
                        else column(budget, "Quantity")] == "Conductivity"]
    width_share = kwf[column(budget, "pack width")]
    assert (width_share.isna() | width_share.astype(str).isin(["", "–", "-", "None", "nan"])).all()  # no width term


def test_report_has_error_bars_and_the_budget_table(table7):
    from labkit.present.report import build_report
    from labkit.present.uncertainty import budget_html, error_bars

    cfg, res, _ = table7
    html = build_report(res.stages, qc=res.qc)
    assert "Uncertainty budget" in html and "scatter (Type A)" in html and "viscosity (method)" in html
    bars = error_bars(res.stages, "permeability_D")
    assert bars["array"][0] == pytest.approx(res.stages["permeability_D_U95"].iloc[0])
    assert error_bars(res.stages.drop(columns=["permeability_D_U95"]), "permeability_D") is None
    assert budget_html({"checks": []}) == ""


def test_cli_bad_uncertainty_value_exits_2_with_one_line(tmp_path, cli):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[uncertainty]\npack_width_absolute = "3 kPa"\n', encoding="utf-8")
    proc = cli("process", SAMPLES / "table7_lab_export.txt", "--config", cfg, "--out", tmp_path / "o")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "uncertainty.pack_width_absolute" in lines[0] and "Traceback" not in proc.stderr
