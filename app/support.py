"""Shared dashboard plumbing: settings, caching by file hash and settings, error display, identity.

Nothing here computes physics: it calls the labkit library and caches its results.
The app runs from a checkout (``app/`` beside ``sample_data/``) or from an installed wheel
(``labkit/app/`` beside ``labkit/sample_data/``): every path is relative to this file.
"""
from __future__ import annotations

import json
import os
import threading
import traceback
from collections import OrderedDict
from pathlib import Path

import streamlit as st

from labkit.errors import LabkitError

APP_DIR = Path(__file__).resolve().parent
VIEWS = APP_DIR / "views"
REPO = APP_DIR.parent  # the checkout, or the installed labkit package
SAMPLE_DIR = REPO / "sample_data"
BENCHMARKS = REPO / "benchmarks"  # the recorded benchmark tables (not in the wheel)
SAMPLE_LOG = SAMPLE_DIR / "synthetic_run.tsv.gz"
SAMPLE_CONFIG = SAMPLE_DIR / "synthetic_run.toml"
FROM_CONFIG = "from the run configuration"


def viscosity_methods():
    """The one tuple of viscosity choices (labkit.constants), as the CLI offers them."""
    from labkit.constants import VISCOSITY_CHOICES

    return list(VISCOSITY_CHOICES)


VISCOSITY_METHODS = viscosity_methods()


def max_upload_mb() -> float:
    """Largest accepted upload in MB (``LABKIT_MAX_UPLOAD_MB``, default 200)."""
    try:
        return float(os.environ.get("LABKIT_MAX_UPLOAD_MB", "200"))
    except ValueError:
        return 200.0


def data_root() -> Path:
    from labkit.storage import data_dir

    root = data_dir()
    root.mkdir(parents=True, exist_ok=True)
    return root


# ---------------------------------------------------------------- text and errors
_MD_SPECIAL = set("\\`*_{}[]()<>#!|~$:&")


def plain(text) -> str:
    """Text from a file (names, headers, notes, warnings) made inert for Streamlit's markdown.

    Markdown's active punctuation is backslash-escaped (CommonMark), and so is a list marker at
    a line's start, so no image, link, HTML, LaTeX, emoji code or emphasis is ever rendered from
    a file's content; it reads as typed.
    """
    import re

    out = "".join("\\" + c if c in _MD_SPECIAL else c for c in str(text))
    out = re.sub(r"(?m)^(\s*)([-+=])", r"\1\\\2", out)
    out = re.sub(r"(?m)^(\s*\d+)([.)])", r"\1\\\2", out)
    return out.replace("\n", "  \n")


def show_error(exc: Exception, page_words: dict | None = None):
    """The CLI's split: a LabkitError in plain words; anything else "internal error: Type", never a crash page.

    ``page_words``: the command line's words -> the page's own controls that do the same (a message
    that advises ``--column-map`` on a page with a mapping table speaks of the table).
    """
    if isinstance(exc, LabkitError):
        text = str(exc)
        for cli, page in (page_words or {}).items():
            text = text.replace(cli, page)
        st.error(plain(text), icon="⚠️")
    else:
        st.error(f"internal error: {type(exc).__name__}. The input is unchanged; please report this with the "
                 "file.", icon="🛑")
        with st.expander("technical details"):
            st.code("".join(traceback.format_exception(exc))[-4000:], language=None)


def current_run():
    return st.session_state.get("run")


def require_run():
    run = current_run()
    if not run:
        st.info("No run loaded yet: upload a log (or load the bundled sample run) on the Upload page.")
        st.page_link(str(VIEWS / "upload.py"), label="Go to Upload", icon="📤")
        st.stop()
    return run


# ---------------------------------------------------------------- display units
def display_units():
    """The session's :class:`labkit.present.display.Units` (the sidebar's choice; default: the user settings file)."""
    from labkit.present.display import Units, resolve_units

    if "units_system" not in st.session_state:
        try:
            u = resolve_units()
        except Exception as exc:  # noqa: BLE001 - a bad settings file is shown, field units used
            show_error(exc)
            u = Units()
        st.session_state["units_system"], st.session_state["width_unit"] = u.system, u.width_unit
    return Units(st.session_state["units_system"], st.session_state.get("width_unit", "mm"))


def units_sidebar():
    """Sidebar: display units (field or SI), the field width unit, and "remember" (the settings file)."""
    from labkit.present.display import Units, save_settings, settings_path

    display_units()
    st.sidebar.selectbox("Display units", ["field", "si"], key="units_system",
                         format_func=lambda s: {"field": "field (psi, °F, D, mD·ft)",
                                                "si": "SI (MPa, °C, µm², µm²·m)"}[s],
                         help="what tables, figures and reports show; files keep their contract columns")
    if st.session_state["units_system"] == "field":
        st.sidebar.radio("Width unit", ["mm", "in"], key="width_unit", horizontal=True)
    if st.sidebar.button("Remember as my default", key="units_save", help=f"writes {settings_path()}"):
        try:
            path = save_settings(Units(st.session_state["units_system"], st.session_state.get("width_unit", "mm")))
            st.sidebar.caption(f"saved in {plain(path)}")
        except OSError as exc:
            st.sidebar.error(plain(f"cannot write the settings file: {exc}"))


# ---------------------------------------------------------------- identity (labkit.identity)
def auth_mode() -> str:
    """``oidc`` (Streamlit's st.login), ``proxy`` (a trusted header) or ``none`` (loopback only)."""
    return os.environ.get("LABKIT_AUTH", "none")


def current_user() -> str | None:
    """The signed-in user's name (what catalog history records as "who"), or the local OS user."""
    mode = auth_mode()
    if mode == "oidc":
        if not st.user.is_logged_in:
            return None
        return st.user.get("name") or st.user.get("email") or st.user.get("sub")
    if mode == "proxy":
        from labkit.identity import identity_from_headers

        trusted = [a for a in os.environ.get("LABKIT_TRUSTED_PROXIES", "").split(",") if a]
        return identity_from_headers(dict(st.context.headers), os.environ.get("LABKIT_TRUSTED_HEADER", ""),
                                     st.context.ip_address, trusted)
    from labkit.identity import local_user

    return local_user()


def signed_in_user() -> str | None:
    """The authenticated user's name (OIDC or trusted proxy), or None on loopback without sign-in."""
    return None if auth_mode() == "none" else current_user()


def require_login():
    """Stop the page with a login prompt unless the user is signed in (when authentication is on)."""
    mode = auth_mode()
    if mode == "none":
        return current_user()
    user = current_user()
    if user:
        return user
    st.title("labkit: sign in")
    if mode == "oidc":
        st.info("This dashboard serves the lab's catalog: sign in with the lab's identity provider.")
        if st.button("Sign in", type="primary", key="login"):
            st.login()
    else:
        st.error("The reverse proxy did not send the user header this dashboard trusts; ask the administrator.")
    st.stop()


# ---------------------------------------------------------------- warm-up
_WARM = threading.Lock()
_warmed = False


def warm_up():
    """Import, once per server process, what the pages after the first need (the unit registry, the
    readers, the workflows, plotly), so that choosing a file or opening a run does not wait for them.

    Called at the end of a script run, after the page was sent: in the script's own thread, since
    two threads importing the same packages at once can each get the other's half-initialised
    module. Does nothing outside a Streamlit server (AppTest, a bare run) and after the first call.
    """
    global _warmed
    from streamlit import runtime

    if _warmed or not runtime.exists():
        return
    with _WARM:
        if _warmed:
            return
        import importlib

        for name in ("labkit.units", "labkit.io", "labkit.workflows", "labkit.present.figures",
                     "plotly.graph_objects", "plotly.subplots"):
            try:
                importlib.import_module(name)
            except Exception:  # noqa: BLE001 - a failed import is reported by the page that needs it
                break
        _warmed = True


# ---------------------------------------------------------------- staging uploads
def stage_upload(name: str, data: bytes, config_bytes: bytes | None, config_name: str | None):
    """Store the raw bytes once (content-addressed, read-only) and remember them in the session."""
    from labkit.config import RunConfig, parse_mapping
    from labkit.storage import StorageError, store_raw

    limit = max_upload_mb() * 1e6
    if len(data) > limit:
        raise StorageError(f"{name}: {len(data) / 1e6:.1f} MB is more than the {max_upload_mb():g} MB limit "
                           "(set LABKIT_MAX_UPLOAD_MB to change it)")
    path, sha, _ = store_raw(data_root(), name, data)
    config_json = ""
    if config_bytes:
        cfg = parse_mapping(config_bytes, config_name or "configuration", "run configuration")
        RunConfig.from_dict(cfg, source=config_name or "configuration")  # validate now, with its name
        config_json = json.dumps(cfg, sort_keys=True)
    st.session_state["staged"] = {"name": name, "sha256": sha, "raw_path": str(path), "config_json": config_json,
                                  "config_name": config_name}
    st.session_state.pop("column_map_json", None)
    st.session_state.pop("mapping_note", None)


def stage_sample():
    stage_upload(SAMPLE_LOG.name, SAMPLE_LOG.read_bytes(), SAMPLE_CONFIG.read_bytes(), SAMPLE_CONFIG.name)


def config_fluid(config_json: str) -> dict:
    """The run configuration's ``[fluid]`` settings (what the Upload page's boxes start from)."""
    from labkit.config import RunConfig

    cfg = RunConfig.from_dict(json.loads(config_json) if config_json else {}, source="configuration")
    return {"viscosity_method": cfg.get("fluid", "viscosity_method", "auto"),
            "salinity_wt_percent": float(cfg.get("fluid", "salinity_wt_percent", 2.0)),
            "given": set((json.loads(config_json) if config_json else {}).get("fluid", {}))}


def open_sample():
    """Make the bundled sample run (with its configuration) the session's run, processed once per server."""
    stage_sample()
    run = dict(st.session_state["staged"], viscosity=None, salinity=None, decimal=None, column_map_json="")
    result, out_dir = run_result(run)
    run["out_dir"] = out_dir
    st.session_state["run"] = run


def preload_sample() -> bool:
    """``LABKIT_PRELOAD_SAMPLE=1`` (``labkit dashboard --sample``): make the sample the session's run, once per
    session. Returns whether this call did."""
    if os.environ.get("LABKIT_PRELOAD_SAMPLE") != "1" or st.session_state.get("preload_done"):
        return False
    st.session_state["preload_done"] = True
    open_sample()
    return True


#: the link parameter that names a run: ``?run=sample`` (the bundled sample) or ``?run=<catalog id>``
RUN_PARAMETER = "run"


def open_linked_run() -> bool:
    """Open the run a link names (``/explorer?run=12``, ``?run=sample``) as the session's run.

    Acts once per session and value, so a run processed or opened later in the session stays the
    current run while the link is still in the address bar. Returns whether this call opened a run.
    A value that names no run raises :class:`LabkitError` in plain words.
    """
    value = st.query_params.get(RUN_PARAMETER)
    if not value or st.session_state.get("linked_run") == value:
        return False
    st.session_state["linked_run"] = value
    if value == "sample":
        open_sample()
        return True
    from labkit.catalog import Catalog

    if not value.isdigit():
        raise LabkitError(f"the link's {RUN_PARAMETER}={value!r} names no run",
                          expected=f"{RUN_PARAMETER}=sample or {RUN_PARAMETER}=<catalog run id>")
    with Catalog(data_root()) as cat:
        row = cat.run(int(value))
    if row.get("removed_at"):
        raise LabkitError(f"catalog run {row['id']} was removed on {row['removed_at']}",
                          expected=f"a run of the catalog (labkit catalog restore {row['id']} brings it back)")
    if row["status"] != "processed":
        raise LabkitError(f"catalog run {row['id']} is {row['status']}, not processed"
                          + (f": {row['error']}" if row.get("error") else ""))
    open_catalog_run(row)
    return True


def link_to_current_run(run_id) -> None:
    """Write the current run's catalog id into the address bar (``?run=<id>``): a reload or a shared link
    opens the same run."""
    if run_id is None:
        return
    value = str(int(run_id))
    st.session_state["linked_run"] = value
    if st.query_params.get(RUN_PARAMETER) != value:
        st.query_params[RUN_PARAMETER] = value


# ---------------------------------------------------------------- caching
@st.cache_data(show_spinner=False, max_entries=32)
def preview(raw_path: str, sha256: str, column_map_json: str, decimal: str | None):
    """The detected layout (columns, units, delimiter, ...) of a stored raw file, from its head only
    (:func:`labkit.io.read_layout`: the time does not grow with the file)."""
    from labkit.io import read_layout

    cmap = json.loads(column_map_json) if column_map_json else None
    return read_layout(raw_path, column_map=cmap, decimal=decimal)


class ProcessingFailed(LabkitError):
    """The catalog recorded a failure for this run (its message names file, line, column)."""


def effective_config(config_json: str, viscosity: str | None, salinity: float | None) -> dict:
    """The run configuration (the user's own part), with the Upload page's overrides where the user made one.

    ``None`` keeps the configuration's value (:func:`labkit.config.with_overrides`, the rule of
    ``labkit process --viscosity/--salinity``).
    """
    from labkit.config import with_overrides

    given = {"fluid.viscosity_method": viscosity, "fluid.salinity_wt_percent": None if salinity is None
             else float(salinity)}
    return with_overrides(json.loads(config_json) if config_json else {},
                          {k: v for k, v in given.items() if v is not None})


def _read_options(column_map_json, decimal):
    return {"column_map": json.loads(column_map_json) if column_map_json else None, "decimal": decimal}


def catalog_conflict(run: dict) -> dict | None:
    """The catalog run these bytes already are, when processing would replace its configuration."""
    from labkit.catalog import Catalog

    cfg = effective_config(run["config_json"], run.get("viscosity"), run.get("salinity"))
    read = {k: v for k, v in _read_options(run["column_map_json"], run.get("decimal")).items() if v}
    with Catalog(data_root()) as cat:
        existing = cat.runs({"raw_sha256": run["sha256"]})
    if not existing:
        return None
    old = existing[0]
    same_cfg = json.loads(old.get("config_json") or "{}") == cfg
    same_read = json.loads(old.get("read_options_json") or "{}") == read
    return None if same_cfg and same_read else old


_RESULTS: OrderedDict[tuple, tuple] = OrderedDict()  # process-wide, like st.cache_resource
_RESULTS_LOCK = threading.Lock()


def processed(raw_path: str, sha256: str, name: str, config_json: str, column_map_json: str,
              viscosity: str | None, salinity: float | None, decimal: str | None, _progress=None, _by=None):
    """A run processed through the catalog (so dashboard uploads are catalog runs), cached by hash and settings.

    Returns ``(ReductionResult, derived folder)``; the result is the catalog's derived outputs
    read back by :func:`labkit.workflows.load_outputs`. The cache is a small
    process-wide LRU keyed by data folder, hash and settings (not ``st.cache_resource``: that
    replays the progress bar's calls on a cache hit, on a page where the bar does not exist).
    """
    key = (str(data_root()), sha256, config_json, column_map_json, viscosity, salinity, decimal)
    with _RESULTS_LOCK:
        if key in _RESULTS:
            _RESULTS.move_to_end(key)
            return _RESULTS[key]
    value = _process(raw_path, config_json, column_map_json, viscosity, salinity, decimal, _progress, _by)
    with _RESULTS_LOCK:
        _RESULTS[key] = value
        while len(_RESULTS) > 8:
            _RESULTS.popitem(last=False)
    return value


def _process(raw_path, config_json, column_map_json, viscosity, salinity, decimal, progress, by):
    """Add to the catalog, process when needed, read the outputs back."""
    from labkit.catalog import Catalog
    from labkit.workflows import load_outputs

    step = progress or (lambda *a: None)
    cfg = effective_config(config_json, viscosity, salinity)
    step(0.1, "adding the run to the catalog")
    with Catalog(data_root()) as cat:  # "who" in the history: by None records the OS user
        run_id, _ = cat.add(raw_path, config=cfg, meta={"added_via": "dashboard"},
                            read_options=_read_options(column_map_json, decimal), by=by, reason="dashboard upload")
        step(0.25, "reading, reducing and writing the outputs")
        run = cat.ensure_processed(run_id)
        root = cat.root
    if run["status"] != "processed":
        raise ProcessingFailed(run["error"] or f"run {run_id} could not be processed")
    step(0.8, "loading the results")
    out = root / run["derived_dir"]
    result = load_outputs(out)
    result.metadata["run_id"] = run_id
    step(1.0, "done")
    return result, str(out)


def calibration_values(run: dict, out_dir) -> tuple[dict, str]:
    """Analytical-model parameters fitted to this run, and where they come from (``({}, "")``: none).

    A calibration made on the Validation page in this session wins; otherwise the
    ``calibration.json`` that ``labkit validate --calibrate`` wrote beside the run's outputs.
    """
    made = st.session_state.get("calibrations", {}).get(run["sha256"])
    if made:
        return dict(made["fitted"]), "calibrated on the Validation page"
    f = Path(out_dir) / "calibration.json"
    if f.is_file():
        doc = json.loads(f.read_text(encoding="utf-8"))
        return {k: p["value"] for k, p in doc.get("parameters", {}).items()}, "calibration.json"
    return {}, ""


def open_catalog_run(run: dict):
    """Make a catalog run the session's current run (its configuration as stored: no overrides)."""
    from labkit.storage import data_dir

    read = json.loads(run.get("read_options_json") or "{}")
    st.session_state["run"] = {
        "name": run["original_name"], "sha256": run["raw_sha256"], "raw_path": str(data_dir() / run["raw_path"]),
        "config_json": run["config_json"], "config_name": None,
        "column_map_json": json.dumps(read["column_map"], sort_keys=True) if read.get("column_map") else "",
        "viscosity": None, "salinity": None, "decimal": read.get("decimal"),
    }


def page_run(title: str):
    """The session's run and its processed result for a page titled ``"{title}: <run name>"``."""
    run = require_run()
    st.title(f"{title}: {plain(run['name'])}")
    try:
        result, out_dir = run_result(run)
    except Exception as exc:  # noqa: BLE001 - shown in plain words, never a crash page
        show_error(exc)
        st.stop()
    show_synthetic_note(result)
    return run, result, out_dir


def show_synthetic_note(result) -> None:
    """The run's "SYNTHETIC DATA" warning, where its file's notes say it is synthetic."""
    from labkit.present.report import synthetic_note

    note = synthetic_note(result.metadata)
    if note:
        st.warning(note, icon="🧪")


def run_result(run, progress=None):
    """The processed result of a session run; ``progress(fraction, text)`` while it is computed."""
    return processed(run["raw_path"], run["sha256"], run["name"], run["config_json"], run["column_map_json"],
                     run.get("viscosity"), run.get("salinity"), run.get("decimal"), _progress=progress,
                     _by=signed_in_user())
