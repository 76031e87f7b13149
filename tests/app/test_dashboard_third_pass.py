"""The dashboard as a lab engineer reads it: criteria in words, counts and sizes as people write them,
the landing page's first line, a bad link, the Product page, the upload of another lab's layout."""
import json
import re

import pytest
from streamlit.testing.v1 import AppTest

from repo_paths import ROOT

APP = str(ROOT / "app" / "streamlit_app.py")
SAMPLE = ROOT / "sample_data"
#: configuration keys and formula shorthand a QC sentence must not show
CODE_NAMES = re.compile(r"width_sensors\.|stages\.conditioning_below|t_0\.975|n_levels|cell\.flow_width|"
                        r"\b0 flow levels")


def text(value):
    return re.sub(r"\\(.)", r"\1", value)


def button(at, label):
    return next(b for b in at.button if b.label == label)


def every_text(at) -> str:
    parts = [e.value for kind in ("markdown", "caption", "warning", "error", "info", "success", "title",
                                  "subheader") for e in getattr(at, kind)]
    parts += [d.value.to_string() for d in [*at.dataframe, *at.table]]
    return text("\n".join(str(p) for p in parts))


@pytest.fixture(scope="module")
def table7_run(tmp_path_factory):
    from labkit.config import load_config
    from labkit.runfolder.process import process_file

    out = tmp_path_factory.mktemp("t7")
    result, _ = process_file(SAMPLE / "table7_lab_export.txt", config=load_config(SAMPLE / "table7_run.toml"),
                             out_dir=out)
    return result, out


# ------------------------------------------------------------------ item: criteria and counts in words
def test_qc_sentences_read_in_words_in_the_cli_summary_and_the_report(table7_run):
    from labkit.present.tables import qc_rows
    from labkit.present.summaries import qc_summary, qc_summary_lines
    from labkit.workflows import report_html

    table7_qc, out = table7_run

    written = json.dumps(table7_qc.qc)
    assert CODE_NAMES.search(written)  # qc.json keeps its sentences as written (the test can fail)
    rows = qc_rows(table7_qc.qc)
    shown = " ".join(r["Measured against criterion"] for r in rows)
    assert not CODE_NAMES.search(shown), shown
    assert "the tolerance set for the two width sensors" in shown
    assert "below the configured conditioning stress" in shown
    assert "stage 1: one flow rate; beta needs at least 3 flow levels" in shown
    lines = " ".join(qc_summary_lines(qc_summary(table7_qc.qc, table7_qc.stages)))
    assert not CODE_NAMES.search(lines)
    report = report_html(out)
    assert "the tolerance set for the two width sensors" in report and not CODE_NAMES.search(report)


def test_in_words_keeps_a_count_of_several_flow_levels():
    from labkit.present.verdicts import display_text

    assert display_text("stage 2: 2 flow levels; beta needs at least 3") == \
        "stage 2: 2 flow levels; beta needs at least 3"
    said = display_text("(|beta| < t u, t = t_0.975(n_levels - 2), u the regression's standard error)")
    assert "t_0.975" not in said and "(flow levels − 2) degrees of freedom" in said


@pytest.mark.parametrize("n, word, many, said", [
    (5, "closure stress", None, "5 closure stresses"), (1, "closure stress", None, "1 closure stress"),
    (2, "hold", None, "2 holds"), (2, "box", None, "2 boxes"), (2, "analysis", "analyses", "2 analyses")])
def test_plural_as_people_write_it(n, word, many, said):
    from labkit.units import plural

    assert plural(n, word, many) == said


@pytest.mark.parametrize("size, said", [(1568, "1.6 kB"), (812, "812 B"), (3_400_000, "3.4 MB"),
                                        (25_000_000, "25 MB"), (1_200_000_000, "1.2 GB")])
def test_file_size_as_people_write_it(size, said):
    from labkit.present.numbers import file_size

    assert file_size(size) == said


def test_history_rows_have_headers_in_words_and_no_none():
    from labkit.present.tables import history_rows

    rows = history_rows([{"changed_at": "2026-05-01T12:00:00+00:00", "action": "set", "key": "mesh",
                          "old_value": None, "new_value": "20/40", "changed_by": "ana", "reason": None}])
    assert rows == [{"When": "2026-05-01 12:00:00 UTC", "Action": "set", "Key": "mesh", "Old value": "–",
                     "New value": "20/40", "By": "ana", "Reason": "–"}]


def upload_table7(at, cfg=True):
    at.file_uploader(key="log_upload").upload("table7_lab_export.txt",
                                              (SAMPLE / "table7_lab_export.txt").read_bytes())
    if cfg:
        at.file_uploader(key="cfg_upload").upload("table7_run.toml", (SAMPLE / "table7_run.toml").read_bytes())
    at.run()
    assert not at.exception
    return at


def test_upload_and_explorer_read_in_words(app):
    upload_table7(app)
    assert any("1.6 kB" in c.value for c in app.caption)  # a 1,568-byte file, not "0.0 MB"
    button(app, "Process run").click().run()
    assert not app.exception and not app.error
    assert not app.get("progress")  # the finished bar is gone
    shown = every_text(app)
    assert "QC against API RP 19D" in shown and not CODE_NAMES.search(shown), CODE_NAMES.search(shown)


# ------------------------------------------------------------------ item: orientation
def test_the_landing_page_says_what_labkit_is_and_where_to_start(app):
    first = text(app.markdown[0].value)
    assert "proppant-conductivity lab log" in first and "Start here" in first and "sample" in first
    assert any(t.value == "Upload a lab run" for t in app.title)


def test_a_link_to_no_run_says_so_without_the_database_and_shows_no_sample(tmp_path, monkeypatch):
    monkeypatch.setenv("LABKIT_DATA", str(tmp_path / "data"))
    monkeypatch.setenv("LABKIT_SETTINGS", str(tmp_path / "settings.toml"))
    monkeypatch.setenv("LABKIT_PRELOAD_SAMPLE", "1")  # `labkit dashboard --sample`: the link still wins
    at = AppTest.from_file(APP, default_timeout=120)
    at.query_params["run"] = "99"
    at.run()
    assert not at.exception
    said = text(at.error[0].value)
    assert "no such run" in said and "99" in said
    assert "sqlite" not in said.lower() and str(tmp_path) not in said
    assert "run" not in at.session_state  # the sample was not opened in its place
    assert any("No run loaded yet" in c.value for c in at.sidebar.caption)


# ------------------------------------------------------------------ item: another lab's layout
GERMAN = SAMPLE / "table7_german_headers.csv"
GERMAN_MAP = SAMPLE / "column_map_german_headers.json"


def test_german_headers_are_matched_as_labs_write_them():
    from labkit.io.channels import alias_index, normalise_name

    index = alias_index()
    said = {"Schließdruck": "closure_pressure", "SCHLIESSDRUCK": "closure_pressure", "Porendruck": "pore_pressure",
            "Durchfluss": "flow_rate", "Durchfluß": "flow_rate", "Differenzdruck": "differential_pressure",
            "Temperatur": "temperature", "Weg 1": "lvdt_1", "Weg rechts": "lvdt_2", "Prüfzeit": "time",
            "Pruefzeit": "time", "Permeabilitaet": "permeability", "Confining pressure": "closure_pressure",
            "Pump rate": "flow_rate"}
    assert {h: index.get(normalise_name(h)) for h in said} == said
    # every alias names one channel only (a header never matches two)
    from labkit.io import load_channels

    owners = {}
    for channel, spec in load_channels().items():
        for alias in [channel, *spec["aliases"]]:
            owners.setdefault(normalise_name(alias), set()).add(channel)
    assert all(len(v) == 1 for v in owners.values()), {k: v for k, v in owners.items() if len(v) > 1}


def test_the_german_sample_is_the_script_output(tmp_path):
    import subprocess
    import sys

    # written to a folder of the test's own: the bundled files are read by other tests meanwhile
    subprocess.run([sys.executable, str(SAMPLE / "make_german_headers.py"), str(tmp_path)], check=True,
                   capture_output=True)
    made = (tmp_path / GERMAN.name).read_bytes(), (tmp_path / GERMAN_MAP.name).read_bytes()
    assert made == (GERMAN.read_bytes(), GERMAN_MAP.read_bytes())
    assert "Schließdruck [bar]" in GERMAN.read_text(encoding="utf-8").splitlines()[0]


def test_missing_channels_in_words():
    from labkit.workflows.uploads import missing_channels

    assert missing_channels(["time", "closure_stress", "lvdt_1", "flow_rate", "differential_pressure",
                             "temperature"]) == []
    said = missing_channels(["time", "closure_pressure", "flow_rate", "temperature", "differential_pressure"])
    assert said == ["the back (pore) pressure at the cell outlet (pore_pressure)",
                    "the pack width (a width sensor lvdt_1 or lvdt_2, a width width_1 or width_2, or the mean width)"]


def test_a_failed_first_attempt_leaves_no_catalog_run(tmp_path):
    from labkit.catalog import Catalog
    from labkit.workflows.uploads import ProcessingFailed, process_upload, store_upload

    path, _ = store_upload(GERMAN.name, GERMAN.read_bytes(), limit_mb=10, root=tmp_path)
    with pytest.raises(ProcessingFailed, match="width_1 or width_2"):  # no pack width without the column map
        process_upload(path, {}, {"column_map": None, "decimal": None}, root=tmp_path)
    with Catalog(tmp_path) as cat:
        assert cat.runs(include_removed=True) == []


def test_upload_with_german_headers_and_a_column_map_gives_the_clis_stages(app, tmp_path):
    import pandas as pd

    from labkit.config import load_config
    from labkit.io import load_column_map
    from labkit.runfolder.process import process_file

    app.file_uploader(key="log_upload").upload(GERMAN.name, GERMAN.read_bytes())
    app.file_uploader(key="cfg_upload").upload("table7_run.toml", (SAMPLE / "table7_run.toml").read_bytes())
    app.run()
    assert not app.exception
    assert button(app, "Process run").disabled
    said = text(next(e.value for e in app.error if "Not yet mapped" in e.value))
    assert "the pack width" in said and "extra_" not in said
    app.file_uploader(key="map_upload").upload(GERMAN_MAP.name, GERMAN_MAP.read_bytes())
    app.run()
    assert not app.exception and not [e for e in app.error if "Not yet mapped" in e.value]
    assert not button(app, "Process run").disabled
    assert "column_map.json" in [b.proto.label for b in app.get("download_button")]
    button(app, "Process run").click().run()
    assert not app.exception and not app.error
    _, cli = process_file(GERMAN, config=load_config(SAMPLE / "table7_run.toml"), column_map=load_column_map(GERMAN_MAP),
                          out_dir=tmp_path / "cli")
    derived = next((tmp_path / "data" / "derived").rglob("stages.csv"))
    pd.testing.assert_frame_equal(pd.read_csv(derived), pd.read_csv(cli / "stages.csv"))


def test_a_column_map_file_round_trips_through_download_and_upload():
    from labkit.workflows.uploads import column_map_text, parse_column_map

    once = parse_column_map(GERMAN_MAP.read_bytes(), GERMAN_MAP.name)
    assert once["columns"]["Messwert Weg li"] == {"channel": "lvdt_1"}
    assert parse_column_map(column_map_text(once).encode(), "column_map.json") == once
    with pytest.raises(Exception, match="mine.json") as err:
        parse_column_map(b'{"columns": {"A": "no_such_channel"}}', "mine.json")
    assert "labkit-column-map" not in str(err.value)


# ------------------------------------------------------------------ item: units everywhere
@pytest.mark.parametrize("system, stress, conductivity", [("field", "psi", "mD·ft"), ("si", "MPa", "µm²·m")])
def test_sandbox_axes_and_sliders_follow_the_unit_system(app, system, stress, conductivity):
    app.selectbox(key="units_system").set_value(system).run()
    app.switch_page("views/sandbox.py").run()
    assert not app.exception
    labels = [s.label for s in app.sidebar.slider]
    assert f"closure stress range up to [{stress}]" in labels
    import plotly.io as pio

    chart = pio.from_json(app.get("plotly_chart")[0].proto.spec)
    assert chart.layout.xaxis.title.text == f"closure stress [{stress}]"
    assert chart.layout.yaxis.title.text == f"conductivity [{conductivity}]"
    x = chart.data[0].x
    if isinstance(x, dict):  # plotly's binary array: {"dtype": ..., "bdata": base64}
        import base64

        import numpy as np

        x = np.frombuffer(base64.b64decode(x["bdata"]), dtype=x["dtype"])
    x_max = max(x)
    # the default range, 20,000 psi = 137.9 MPa (1 psi = 6,894.757 Pa), drawn in the display unit
    assert x_max == pytest.approx(20000 if system == "field" else 138, rel=1e-3 if system == "field" else 1e-9)


def test_metadata_read_as_people_write_it():
    from labkit.present.units import Units
    from labkit.present.verdicts import meta_text

    assert meta_text("2 lb/ft**2") == "2 lb/ft²"
    # 121.1 °C = 121.1 · 9/5 + 32 = 249.98 °F, shown to 0.1 degree
    assert meta_text("121.1 degC") == "250 °F" and meta_text("121.1 degC", Units("si")) == "121.1 °C"
    assert meta_text("250 degF", Units("si")) == "121.1 °C"
    assert meta_text("P 20/40 2 lb/ft**2") == "P 20/40 2 lb/ft²" and meta_text("20/40") == "20/40"


def test_catalog_labels_and_metadata_follow_the_unit_system(tmp_path, monkeypatch):
    from labkit.catalog import Catalog

    data = tmp_path / "data"
    monkeypatch.setenv("LABKIT_DATA", str(data))
    monkeypatch.setenv("LABKIT_SETTINGS", str(tmp_path / "settings.toml"))
    with Catalog(data) as cat:
        cat.add(SAMPLE / "table7_lab_export.txt", meta={"concentration": "2 lb/ft**2", "temperature": "121.1 degC"})
    at = AppTest.from_file(APP, default_timeout=120)
    at.run()
    at.switch_page("views/catalog.py").run()
    assert not at.exception
    assert list(at.dataframe[0].value["Concentration"]) == ["2 lb/ft²"]
    assert any(t.label == "At stresses [psi] (optional)" for t in at.text_input)
    assert at.text_input(key="meta_1_temperature_field").value == "250 °F"
    at.selectbox(key="units_system").set_value("si").run()
    assert any(t.label == "At stresses [MPa] (optional)" for t in at.text_input)
    assert at.text_input(key="meta_1_temperature_si").value == "121.1 °C"
    # saving the form unchanged changes nothing: the stored text is kept where the box was not edited
    next(b for b in at.button if b.label == "Save metadata").click().run()
    assert not at.exception and at.success[0].value == "Nothing changed."
    with Catalog(data) as cat:
        assert cat.run(1)["meta"]["temperature"] == "121.1 degC"


# ------------------------------------------------------------------ item: the compact first table
def test_the_compact_stage_table_holds_what_a_lab_reports_first(table7_run):
    import pandas as pd

    from labkit.present.tables import compact_stage_table, display_table
    from labkit.present.units import Units
    from labkit.present.verdicts import stage_qc

    result, out = table7_run
    stages = pd.read_csv(out / "stages.csv")
    for units in (Units(), Units("si")):
        compact, full = compact_stage_table(stages, units, result.qc), display_table(stages, units)
        heads = list(compact[0])
        assert heads == ["Stage", units.column_header("closure_stress_psi"), units.column_header("permeability_D"),
                         units.column_header("conductivity_mDft"), units.column_header("width_mm"), "QC"]
        assert all(compact[0][h] == full[0][h] for h in heads[1:5])  # the values the full table shows
    assert compact_stage_table(stages, Units(), result.qc)[0]["Stage"] == "1 (cond.)"
    qc = {"findings": [{"stage": 2, "severity": "warning"}, {"stage": 2, "severity": "warning"},
                       {"stage": 3, "severity": "info"}, {"stage": None, "severity": "warning"}]}
    assert [stage_qc(qc, s) for s in (1, 2, 3)] == ["✓", "⚠ 2 warnings", "✓"]


def test_explorer_shows_the_compact_table_first_and_all_columns_on_a_click(app):
    upload_table7(app)
    button(app, "Process run").click().run()
    app.switch_page("views/explorer.py").run()
    assert not app.exception
    compact = next(t.value for t in app.table if "QC" in t.value.columns)
    assert list(compact["Permeability [D]"])[0].startswith("547 ± ") and "Hold [h]" not in compact.columns
    assert not [d for d in app.dataframe if "Hold [h]" in d.value.columns]
    app.toggle(key="stage_table_all").set_value(True).run()
    full = next(d.value for d in app.dataframe if "Hold [h]" in d.value.columns)
    assert list(full["Permeability [D]"]) == list(compact["Permeability [D]"])
    # the download keeps every contract column, in the contract's order, the display columns after them
    import pandas as pd

    from labkit.present.tables import with_display_columns

    stages = pd.read_csv(__import__("pathlib").Path(app.session_state["run"]["out_dir"]) / "stages.csv")
    shown = with_display_columns(stages, run_display_units(app))
    assert list(shown.columns[:len(stages.columns)]) == list(stages.columns)
    assert any(b.proto.label.startswith("stages.csv") for b in app.get("download_button"))


def run_display_units(at):
    from labkit.present.units import Units

    return Units(at.session_state["units_system"])


# ------------------------------------------------------------------ item: figures
def test_log_axis_spans_the_data_to_1_2_5_ticks():
    from labkit.present.figures import log_range

    # the analytical curve at ~130 D under stages up to 600 D: the axis runs from the 100 tick to the 1,000 one
    low, high = (10 ** x for x in log_range([130.0, 547.0, 600.0]))
    assert low == pytest.approx(100) and high == pytest.approx(1000)
    low, high = (10 ** x for x in log_range([0.26, 2.54]))
    assert low == pytest.approx(0.2) and high == pytest.approx(5)
    assert log_range([0.0, -1.0, float("nan")]) is None


def test_stress_figures_keep_their_plot_area_and_title_clear(table7_run):
    import numpy as np

    from labkit.models.datasets import load_bundled
    from labkit.present.figures import MIN_HEIGHT, stress_figure

    result, _ = table7_run
    curves = {n: load_bundled(n) for n in ("thesis-dem", "thesis-lab", "tds:maxprop-isp-g2-1630")}
    fig = stress_figure("permeability", result.stages, curves, title="Validation of table7 against thesis-dem")
    layout = fig.layout
    assert layout.legend.orientation == "h" and layout.legend.y < 0  # below the plot area
    plot_px = layout.height - layout.margin.t - layout.margin.b
    assert layout.height >= MIN_HEIGHT and plot_px >= 250
    assert layout.title.x == 0 and layout.title.xanchor == "left" and layout.margin.t >= 80
    values = np.concatenate([np.asarray(t.y, float) for t in fig.data])
    low, high = (10 ** x for x in layout.yaxis.range)
    assert low <= np.nanmin(values) and high >= np.nanmax(values)
    names = [t.name for t in fig.data]
    assert "MaxPROP ISP G2 16/30 (Schlumberger) data sheet" in names and not any("tds:" in n for n in names)


def test_a_quantity_the_data_sheet_lacks_is_said_so():
    from types import SimpleNamespace

    from labkit.present.verdicts import comparison_lines, curve_label

    comp = SimpleNamespace(tolerance=0.1, model_name="tds:maxprop-isp-g2-1630",
                           model_attrs={"method": "technical data sheet"},
                           summary={"width": {"n": 0}}, excluded=[{"quantity": "permeability"}])
    assert comparison_lines(comp) == ["Pack width: the data sheet has no pack width data"]
    comp.excluded = [{"quantity": "width"}]
    assert comparison_lines(comp) == ["Pack width: no common stresses"]
    assert curve_label("tds:interprop-1630 (2 lb/ft², 250 °F)") == "InterProp 16/30 (Saint-Gobain) data sheet (2 lb/ft², 250 °F)"
    assert curve_label("thesis-dem") == "thesis-dem"


def test_the_catalog_list_is_compact_first(tmp_path, monkeypatch):
    from labkit.catalog import Catalog

    data = tmp_path / "data"
    monkeypatch.setenv("LABKIT_DATA", str(data))
    monkeypatch.setenv("LABKIT_SETTINGS", str(tmp_path / "settings.toml"))
    with Catalog(data) as cat:
        cat.add(SAMPLE / "table7_lab_export.txt", meta={"proppant": "MaxPROP ISP G2", "mesh": "16/30"})
    at = AppTest.from_file(APP, default_timeout=120)
    at.run()
    at.switch_page("views/catalog.py").run()
    assert list(at.dataframe[0].value.columns) == ["Id", "Name", "Proppant", "Mesh", "Concentration", "Holds",
                                                   "Status"]
    at.toggle(key="catalog_table_all").set_value(True).run()
    assert {"sha256", "Added", "Viscosity method", "Records"} <= set(at.dataframe[0].value.columns)
