"""Catalog: every run of the data folder (uploads included), its status, and opening one."""
import streamlit as st

import support

st.title("Run catalog")
from labkit.catalog import Catalog  # noqa: E402

try:
    with Catalog(support.data_root()) as cat:
        runs = cat.runs()
        stage_counts = {r["id"]: len(cat.run(r["id"])["stages"]) for r in runs}
        path = cat.path
except Exception as exc:  # noqa: BLE001
    support.show_error(exc)
    st.stop()

st.caption(f"{len(runs)} run(s) in {path}. Raw files are stored once, read-only, by sha256; "
           "`labkit reprocess` brings every run up to date from the command line.")
if not runs:
    st.info("The catalog is empty: process a run on the Upload page, or `labkit catalog add LOG`.")
    st.stop()

table = [{"id": r["id"], "status": r["status"], "name": r["original_name"], "added": r["added_at"],
          "proppant": r["meta"].get("proppant", ""), "mesh": r["meta"].get("mesh", ""),
          "stages": stage_counts[r["id"]], "records": r.get("row_count"), "viscosity": r.get("viscosity_method"),
          "sha256": r["raw_sha256"][:12], "error": r["error"] or ""} for r in runs]
st.dataframe(table, hide_index=True, width="stretch", key="catalog_table")

ids = [r["id"] for r in runs if r["status"] == "processed"]
if ids:
    choice = st.selectbox("Run", ids, format_func=lambda i: f"{i}: {next(r['original_name'] for r in runs if r['id'] == i)}",
                          key="catalog_pick")
    if st.button("Open in the explorer", key="catalog_open"):
        support.open_catalog_run(next(r for r in runs if r["id"] == choice))
        st.switch_page(str(support.REPO / "app" / "views" / "explorer.py"))
