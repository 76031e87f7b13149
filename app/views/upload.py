"""Upload: a lab log (any format labkit reads), an optional run config, the detected mapping."""
import json

import streamlit as st

import support

st.title("Upload a lab run")
st.write("Drop a conductivity log exported by the acquisition system: comma, semicolon or tab delimited, "
         "decimal point or comma, units in the headers (`Pc [bar]`), optionally gzip-compressed. "
         f"Files up to {support.max_upload_mb():g} MB.")

col_log, col_cfg = st.columns([3, 2])
with col_log:
    log_file = st.file_uploader("Lab log", key="log_upload", help="CSV/TSV/TXT export, or .gz of one")
with col_cfg:
    cfg_file = st.file_uploader("Run configuration (optional)", type=["toml", "json"], key="cfg_upload",
                                help="cell width, port spacing, sensor zero offsets, salinity … "
                                     "(schemas/run_config.schema.json)")
    use_sample = st.button("Load the bundled sample run", help="sample_data/synthetic_run.tsv.gz (synthetic, 254 h)")

settings = st.columns(3)
viscosity = settings[0].selectbox("Viscosity method", support.VISCOSITY_METHODS, index=0,
                                  help="auto: the fastest method within 0.05 % of the IAPWS + Mao–Duan reference")
salinity = settings[1].number_input("KCl salinity [wt %]", min_value=0.0, max_value=26.0, value=2.0, step=0.5)
decimal_choice = settings[2].selectbox("Decimal mark", ["detect", ".", ","], index=0)
decimal = None if decimal_choice == "detect" else decimal_choice


try:
    if use_sample:
        support.stage_sample()
    elif log_file is not None:
        staged = st.session_state.get("staged")
        cfg_bytes = cfg_file.getvalue() if cfg_file is not None else None
        marker = (log_file.file_id if hasattr(log_file, "file_id") else log_file.name,
                  cfg_file.name if cfg_file is not None else None)
        if st.session_state.get("staged_marker") != marker:
            support.stage_upload(log_file.name, log_file.getvalue(), cfg_bytes, cfg_file.name if cfg_file else None)
            st.session_state["staged_marker"] = marker
except Exception as exc:  # noqa: BLE001 - shown to the user, never a crash page
    support.show_error(exc)
    st.session_state.pop("staged", None)
    st.stop()

staged = st.session_state.get("staged")
if not staged:
    st.stop()

st.subheader(f"Detected layout of {staged['name']}")
try:
    meta = support.preview(staged["raw_path"], staged["sha256"], st.session_state.get("column_map_json", ""),
                           decimal)
except Exception as exc:  # noqa: BLE001
    support.show_error(exc)
    st.stop()

st.caption(f"{meta['row_count']:,} records · {meta['delimiter']}-delimited · decimal '{meta['decimal']}' · "
           f"{meta['encoding']} · time as {meta['time_format']} · sha256 {meta['sha256'][:16]}…")
for w in meta["warnings"]:
    st.warning(w)
if meta.get("preamble"):
    st.caption("File notes: " + "; ".join(f"{k}: {v}" for k, v in meta["preamble"].items()))

from labkit.io import load_channels  # noqa: E402

channel_options = ["(keep as extra column)", *load_channels()]
rows = [{"header": c["header"], "channel": c["channel"] if not c["channel"].startswith("extra_")
         else "(keep as extra column)", "unit": c["unit"] or ""} for c in meta["columns"]]
edited = st.data_editor(
    rows, key="mapping_editor", hide_index=True, width="stretch", disabled=["header"],
    column_config={
        "header": st.column_config.TextColumn("column header in the file"),
        "channel": st.column_config.SelectboxColumn("labkit channel", options=channel_options, required=True),
        "unit": st.column_config.TextColumn("unit", help="any unit pint reads: bar, psi, psia, mm, ml/min, degC"),
    },
)
if list(edited) != rows:
    cmap = {"columns": {r["header"]: ({"channel": r["channel"]} if r["channel"] != "(keep as extra column)"
                                      else {"channel": "extra_column"}) | ({"unit": r["unit"]} if r["unit"] else {})
                        for r in edited}, "ignore": []}
    new_json = json.dumps(cmap, sort_keys=True)
    if st.session_state.get("column_map_json") != new_json:
        st.session_state["column_map_json"] = new_json
        st.rerun()

if st.button("Process run", type="primary"):
    run = dict(staged, viscosity=viscosity, salinity=float(salinity), decimal=decimal,
               column_map_json=st.session_state.get("column_map_json", ""))
    try:
        result, out_dir = support.run_result(run)
    except Exception as exc:  # noqa: BLE001
        support.show_error(exc)
        st.stop()
    run["out_dir"] = out_dir
    st.session_state["run"] = run
    counts = result.qc["counts"]
    st.success(f"Processed {result.metadata['row_count']:,} records into {len(result.stages)} stages "
               f"(viscosity {result.metadata.get('viscosity_method')}; QC: {counts['warning']} warning(s)).")
    st.page_link(str(support.REPO / "app" / "views" / "explorer.py"), label="Open the run explorer", icon="📈")
