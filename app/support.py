"""The dashboard's settings: where the app, the sample and the data folder are, the upload limit, and the
warm-up of the server. The other shared parts: :mod:`page_errors` (text and errors), :mod:`sign_in`
(identity), :mod:`uploads` (staging and processing an upload), :mod:`run_state` (the session's run).

Nothing here computes physics.
The app runs from a checkout (``app/`` beside ``sample_data/``) or from an installed wheel
(``labkit/app/`` beside ``labkit/sample_data/``): every path is relative to this file.
"""
from __future__ import annotations

import os
import threading
from pathlib import Path

APP_DIR = Path(__file__).resolve().parent
VIEWS = APP_DIR / "views"
REPO = APP_DIR.parent  # the checkout, or the installed labkit package
SAMPLE_DIR = REPO / "sample_data"
BENCHMARKS = REPO / "benchmarks"  # the recorded benchmark tables (not in the wheel)
SAMPLE_LOG = SAMPLE_DIR / "synthetic_run.tsv.gz"
SAMPLE_CONFIG = SAMPLE_DIR / "synthetic_run.toml"
FROM_CONFIG = "from the run configuration"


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


# ---------------------------------------------------------------- warm-up
#: what the pages after the first need (the unit registry, the readers, the workflows, plotly), in order
WARM_MODULES = ("labkit.units", "labkit.io", "labkit.workflows", "labkit.present.figures", "plotly.graph_objects",
                "plotly.subplots")
#: script runs and the warm-up never import at the same time: two threads importing one package at once
#: can each get the other's half-initialised module. A script run waits for the module being warmed
#: to finish; the warm-up imports its next module only while no script runs.
_GATE = threading.Condition()
_running = 0  # script runs in progress
_importing = False  # the warm-up is importing (or processing the sample)
_warmed = False
_background = False  # the launcher warmed before serving (:func:`warm_before_serving`)


#: the packages two script runs can import at once only after either has imported them whole
SHARED_HEAVY = ("pandas", "plotly.graph_objects")


def _heavy_imported() -> bool:
    """True when every package of :data:`SHARED_HEAVY` is imported and initialised."""
    import sys

    for name in SHARED_HEAVY:
        module = sys.modules.get(name)
        spec = getattr(module, "__spec__", None)
        if module is None or getattr(spec, "_initializing", False):
            return False
    return True


def begin_script_run():
    """At the top of every script run, before it imports anything: waits while the warm-up imports, and,
    until :data:`SHARED_HEAVY` is imported, while another script runs (the first runs after the server's
    start: a page opened while the first one still imports would get a half-initialised pandas)."""
    global _running
    with _GATE:
        while _importing or (_running and not _heavy_imported()):
            _GATE.wait()
        _running += 1


def end_script_run():
    """At the end of every script run (also one that stopped early or raised)."""
    global _running
    with _GATE:
        _running -= 1
        _GATE.notify_all()


def _exclusive(work, wait: bool = True):
    """Run ``work()`` while no script runs (and none starts): True when done, False when it raised,
    None when a script was running and ``wait`` is False (nothing done)."""
    global _importing
    with _GATE:
        while _running:
            if not wait:
                return None
            _GATE.wait()
        _importing = True
    try:
        work()
        return True
    except Exception:  # noqa: BLE001 - a failed import is reported by the page that needs it
        return False
    finally:
        with _GATE:
            _importing = False
            _GATE.notify_all()


def _warm_modules(wait: bool = True) -> bool:
    """Import :data:`WARM_MODULES`, each while no script runs; False when a script was running and
    ``wait`` is False (the rest is left for later)."""
    import importlib

    for name in WARM_MODULES:
        done = _exclusive(lambda name=name: importlib.import_module(name), wait)
        if done is None:
            return False
        if not done:
            break
    return True


def warm_up():
    """Import, once per server process, what the pages after the first need (:data:`WARM_MODULES`), so
    that choosing a file or opening a run does not wait for them.

    Called at the end of a script run, after the page was sent, in the script's own thread, one
    module at a time while no other script runs (with one running, the end of a later run goes on).
    Does nothing outside a Streamlit server (AppTest, a bare run), once done, or when the launcher
    warmed before serving (:func:`warm_before_serving`).
    """
    global _warmed
    from streamlit import runtime

    if _warmed or _background or not runtime.exists():
        return
    _warmed = _warm_modules(wait=False)


#: what the explorer's first view needs beside :data:`WARM_MODULES` (the explorer's own formatting, the
#: page modules), imported before the server serves
FIRST_VIEW_MODULES = ("labkit.workflows.uploads", "labkit.present.summaries", "labkit.present.uncertainty",
                      "labkit.present.tables", "labkit.present.pdf", "page_errors", "sign_in", "uploads", "run_state",
                      "panels")
#: what reading a run folder back needs (records.nc), which the first page does not: imported once the
#: server serves, while a browser loads the page's scripts (a script run waits for the module in hand)
AFTER_SERVING_MODULES = ("xarray", "netCDF4")


def warm_before_serving(sample: bool = False) -> float:
    """Import what the pages need (:data:`WARM_MODULES`, :data:`FIRST_VIEW_MODULES`) and, with ``sample``,
    open the bundled sample run processed (from labkit's cache folder where it was processed before:
    :func:`uploads.processed`), in the calling thread, before Streamlit starts (``labkit dashboard``:
    app/launch.py); then start a thread that imports :data:`AFTER_SERVING_MODULES` once the server
    has started, each while no script runs (:func:`_exclusive`). The first page and the first
    explorer find the work done; script runs' own warm-up (:func:`warm_up`) does nothing. A module
    that fails to import is left to the page that needs it. Returns the seconds spent before serving.

    Imports and processing are CPU work under the interpreter's one lock: in a thread beside
    Streamlit's start they would slow it by as much as they take. Only the modules the first page
    does not use are left for the time a browser spends loading the page's scripts, when the
    server is otherwise idle.
    """
    global _warmed, _background
    import importlib
    import time

    t0 = time.perf_counter()
    _background = True
    for name in WARM_MODULES + FIRST_VIEW_MODULES:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - reported by the page that needs it
            pass
    if sample:  # the sample read back imports AFTER_SERVING_MODULES too
        try:
            _process_sample()
        except Exception:  # noqa: BLE001 - the page opening the sample shows the error
            pass
    _warmed = True
    spent = time.perf_counter() - t0

    def after_serving():
        _server_started()
        for name in AFTER_SERVING_MODULES:
            _exclusive(lambda name=name: importlib.import_module(name))

    threading.Thread(target=after_serving, name="labkit-warm-up", daemon=True).start()
    return spent


def _server_started(timeout: float = 60.0) -> None:
    """Return once Streamlit's runtime has started (it then serves), or after ``timeout`` seconds."""
    import time

    from streamlit import runtime
    from streamlit.runtime.runtime import RuntimeState

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if runtime.exists() and runtime.get_instance().state is not RuntimeState.INITIAL:
                return
        except Exception:  # noqa: BLE001 - a Streamlit without these: warm now
            return
        time.sleep(0.02)


def _process_sample():
    """The bundled sample run processed into the data folder's catalog, as the first page opening it
    would (:func:`run_state.open_sample`); its result is then in the server's cache of processed runs."""
    import uploads

    staged = uploads.sample_stored()
    uploads.processed(staged["raw_path"], staged["sha256"], staged["name"], staged["config_json"], "", None, None,
                      None)
