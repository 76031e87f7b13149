"""Validation: compare the run's stages with a model; figures like thesis Figs. 84-87; downloads."""
import json
from pathlib import Path

import numpy as np
import streamlit as st

import support

run, result, out_dir = support.page_run("Validation")

from labkit.models import datasets  # noqa: E402
from labkit.pipeline import model_parameters  # noqa: E402
from labkit.report import build_report, difference_figure, stress_figure  # noqa: E402
from labkit.validation import analytical_curve, analytical_stress_grid, compare  # noqa: E402

stages = result.stages
run_info = result.metadata  # run.json of the catalog's outputs: source, sha256, config, versions

choices = ["analytical (Li et al. 2015)", "thesis-dem (DEM–FEM–CFD, Table 9)", "thesis-lab (Table 8)",
           *[f"data sheet: {n}" for n in datasets.bundled_names() if n.startswith("tds:")], "uploaded simulation file"]
choice = st.radio("Model", choices, horizontal=False, key="model_choice")
tolerance = st.slider("pass/fail tolerance [%]", 1.0, 30.0, 10.0, 0.5)


@st.cache_data(show_spinner=False, max_entries=16)
def analytical(stress_tuple, params_json):
    params = json.loads(params_json)
    return analytical_curve(np.array(stress_tuple), params)


defaults = model_parameters(stages, {"config": result.metadata.get("config")})
with st.expander("analytical-model parameters", expanded=choice.startswith("analytical")):
    c = st.columns(4)
    params = {
        "proppant_diameter": c[0].number_input("proppant diameter D1 [mm]", 0.05, 5.0,
                                               float(defaults["proppant_diameter"].magnitude), 0.01),
        "initial_width": c[1].number_input("initial width D [mm]", 0.1, 30.0,
                                           float(defaults["initial_width"].magnitude), 0.01),
        "proppant_modulus": c[2].number_input("proppant modulus E1 [MPa]", 10.0, 1e6,
                                              float(defaults["proppant_modulus"].magnitude), 100.0),
        "formation_modulus": c[3].number_input("formation modulus E2 [MPa]", 10.0, 1e6,
                                               float(defaults["formation_modulus"].magnitude), 100.0),
        "proppant_poisson": c[0].number_input("proppant Poisson ratio ν1", 0.0, 0.5, defaults["proppant_poisson"], 0.01),
        "formation_poisson": c[1].number_input("formation Poisson ratio ν2", 0.0, 0.5, defaults["formation_poisson"],
                                               0.01),
        "formation_thickness": c[2].number_input("formation thickness D2 [mm]", 0.0, 200.0,
                                                 float(defaults["formation_thickness"].magnitude), 1.0),
        "distance_coefficient": c[3].number_input("distance coefficient K", 1.0, 5.0, 1.0, 0.05),
    }
stress_grid = tuple(analytical_stress_grid(stages).tolist())
analytic = analytical(stress_grid, json.dumps(params, sort_keys=True))

model, model_name, model_inputs = None, None, []
try:
    if choice.startswith("analytical"):
        model, model_name = analytic, "analytical (Li et al. 2015)"
    elif choice.startswith("thesis-dem"):
        model, model_name = datasets.load_bundled("thesis-dem"), "thesis-dem"
    elif choice.startswith("thesis-lab"):
        model, model_name = datasets.load_bundled("thesis-lab"), "thesis-lab"
    elif choice.startswith("data sheet"):
        model_name = choice.split(": ", 1)[1]
        model = datasets.load_bundled(model_name)
    else:
        up = st.file_uploader("simulation result (CSV or netCDF, labkit-model-curve/1)", type=["csv", "nc"],
                              key="model_upload")
        if up is None:
            st.info("Upload a model curve: CSV with closure_stress_psi and permeability_D / width_mm / "
                    "conductivity_mDft, or netCDF in the documented format (schemas/model_curve.schema.json).")
            st.stop()
        from labkit.storage import safe_filename, store_raw

        path, sha, _ = store_raw(support.data_root(), safe_filename(up.name), up.getvalue())
        model, model_name = datasets.load_model_curve(path), up.name
        model_inputs = [(f"model {up.name}", sha)]
except Exception as exc:  # noqa: BLE001
    support.show_error(exc)
    st.stop()

comparison = compare(stages, model, model_name=model_name, tolerance=tolerance / 100.0)
curves = {model_name: model}
if model is not analytic:
    curves["analytical (Li et al. 2015)"] = analytic

verdict = "PASS" if comparison.passed else "FAIL"
(st.success if comparison.passed else st.error)(
    f"{verdict} against {model_name} at ±{tolerance:g} %: " + "; ".join(
        f"{q} max {s['max_abs_rel_diff_percent']:.2f} %" for q, s in comparison.summary.items() if s["n"]))
for e in comparison.excluded:
    st.caption(f"left out: {e['quantity']} at {e['closure_stress_psi']:.0f} psi ({e['reason']})")

cols = st.columns(2)
for i, q in enumerate(("permeability", "width", "conductivity")):
    cols[i % 2].plotly_chart(stress_figure(q, stages, curves), width="stretch", key=f"val_{q}")
if len(comparison.table):
    cols[1].plotly_chart(difference_figure(comparison), width="stretch", key="val_diff")

st.subheader("Differences (measured − model; relative to the model)")
st.dataframe(comparison.table, hide_index=True, width="stretch", key="val_table")

st.subheader("Downloads")
from labkit.io import csv_text  # noqa: E402


def csv_bytes(frame):
    return csv_text(frame).encode("utf-8")


qc = result.qc
inputs = [("raw log", run["sha256"]), *model_inputs]


def report_bytes():
    """Built only when the button is pressed (deferred download data): the report inlines plotly.js."""
    return build_report(stages, run=run_info, qc=qc, comparison=comparison, curves=curves,
                        inputs=inputs).encode("utf-8")


d = st.columns(4)
d[0].download_button("report.html", report_bytes, file_name="report.html", mime="text/html", key="dl_report")
d[1].download_button("stages.csv", lambda: csv_bytes(stages), file_name="stages.csv", mime="text/csv",
                     key="dl_stages")
d[2].download_button("validation.csv", lambda: csv_bytes(comparison.table), file_name="validation.csv",
                     mime="text/csv", key="dl_validation")
nc = Path(out_dir) / "records.nc"
if nc.exists():
    d[3].download_button("records.nc", nc.read_bytes, file_name="records.nc", mime="application/x-netcdf",
                         key="dl_records")
