"""The dashboard's warm-up and its script runs take turns to import (app/support.py): a script run never
imports while the warm-up does, the warm-up never imports while a script runs, and a script run's own
warm-up never waits for another session's run. ``labkit dashboard`` warms before the server serves
(app/launch.py)."""
import threading
import time

import pytest

from repo_paths import APP

APP_DIR = APP.parent


@pytest.fixture
def support(monkeypatch):
    """app/support.py as the app imports it, with the warm-up's state of a server just started."""
    monkeypatch.syspath_prepend(str(APP_DIR))
    import support as module

    for name, value in (("_running", 0), ("_importing", False), ("_warmed", False), ("_background", False)):
        monkeypatch.setattr(module, name, value)
    return module


def _in_thread(fn):
    t = threading.Thread(target=fn, daemon=True)
    t.start()
    return t


def test_the_warm_up_waits_for_a_running_script(support):
    done = threading.Event()
    support.begin_script_run()
    t = _in_thread(lambda: support._exclusive(done.set))
    assert not done.wait(0.3), "the warm-up imported while a script ran"
    support.end_script_run()
    t.join(10)
    assert done.is_set()


def test_a_script_run_waits_for_the_module_being_warmed(support):
    importing, release, started = threading.Event(), threading.Event(), threading.Event()

    def work():
        importing.set()
        release.wait(10)

    warm = _in_thread(lambda: support._exclusive(work))
    assert importing.wait(10)

    def script():
        support.begin_script_run()
        started.set()
        support.end_script_run()

    run = _in_thread(script)
    assert not started.wait(0.3), "a script run started while the warm-up imported"
    release.set()
    warm.join(10)
    run.join(10)
    assert started.is_set() and support._running == 0


def test_a_script_runs_warm_up_does_not_wait_for_another_sessions_run(support, monkeypatch):
    monkeypatch.setattr("streamlit.runtime.exists", lambda: True)
    monkeypatch.setattr(support, "WARM_MODULES", ("labkit_tests_no_such_module",))
    support.begin_script_run()  # another session's run, still going
    t0 = time.monotonic()
    support.warm_up()
    assert time.monotonic() - t0 < 1 and not support._warmed  # left for the end of a later run
    support.end_script_run()
    support.warm_up()
    assert support._warmed


def test_the_launcher_warms_before_serving_what_the_pages_import(support, monkeypatch):
    monkeypatch.setattr(support, "WARM_MODULES", ("labkit.io", "labkit_tests_no_such_module"))
    monkeypatch.setattr(support, "FIRST_VIEW_MODULES", ("labkit.units",))
    monkeypatch.setattr(support, "AFTER_SERVING_MODULES", ("labkit.config",))
    served = threading.Event()
    monkeypatch.setattr(support, "_server_started", lambda: served.wait(30))
    imported, processed = [], []
    import importlib

    original = importlib.import_module
    asked = ("labkit.io", "labkit_tests_no_such_module", "labkit.units", "labkit.config")  # (not what they import)
    monkeypatch.setattr(importlib, "import_module",
                        lambda name, *a: (name in asked and imported.append(name), original(name, *a))[1])
    monkeypatch.setattr(support, "_process_sample", lambda: processed.append(True))
    support.warm_before_serving()
    # in order, in the calling thread, and a module that fails to import leaves the rest to do
    assert imported == ["labkit.io", "labkit_tests_no_such_module", "labkit.units"] and not processed
    monkeypatch.setattr("streamlit.runtime.exists", lambda: True)
    support.warm_up()  # a script run's own warm-up has nothing left to do
    assert imported == ["labkit.io", "labkit_tests_no_such_module", "labkit.units"]
    support.begin_script_run()  # a page running when the server has started: the thread waits for it
    served.set()
    time.sleep(0.3)
    assert "labkit.config" not in imported
    support.end_script_run()
    deadline = time.monotonic() + 30
    while "labkit.config" not in imported and time.monotonic() < deadline:
        time.sleep(0.02)
    assert imported[3:] == ["labkit.config"]
    support.warm_before_serving(sample=True)
    assert processed == [True]


def test_the_after_serving_warm_up_waits_for_the_server_to_start(support, monkeypatch):
    from types import SimpleNamespace

    from streamlit.runtime.runtime import RuntimeState

    server = SimpleNamespace(state=RuntimeState.INITIAL)
    monkeypatch.setattr("streamlit.runtime.exists", lambda: True)
    monkeypatch.setattr("streamlit.runtime.get_instance", lambda: server)
    t0 = time.monotonic()
    support._server_started(timeout=0.5)  # never started: gives up after the timeout
    assert time.monotonic() - t0 >= 0.5
    done = threading.Event()
    t = _in_thread(lambda: (support._server_started(timeout=30), done.set()))
    assert not done.wait(0.3)
    server.state = RuntimeState.NO_SESSIONS_CONNECTED
    t.join(5)
    assert done.is_set()


def test_the_launchers_component_filter_agrees_with_streamlits(support, monkeypatch):
    """app/launch.py's quicker filter of the distributions Streamlit scans for components gives
    Streamlit's answer for every installed distribution and for made-up ones of each kind."""
    import importlib.metadata
    from email import message_from_string

    from streamlit.components.v2 import manifest_scanner

    import launch

    full = manifest_scanner._is_likely_streamlit_component_package
    monkeypatch.setattr(manifest_scanner, "_is_likely_streamlit_component_package", full)
    assert launch.quick_component_filter()
    quick = manifest_scanner._is_likely_streamlit_component_package
    assert quick is not full and launch.quick_component_filter()
    assert manifest_scanner._is_likely_streamlit_component_package is quick  # replaced once only

    class Made:
        """A distribution with only a METADATA file (``text``)."""

        def __init__(self, text):
            self.text = text

        def read_text(self, name):
            return self.text if name == "METADATA" else None

        @property
        def metadata(self):
            return message_from_string(self.text)

        @property
        def name(self):
            return self.metadata["Name"]

    made = [Made("Metadata-Version: 2.1\n" + t) for t in (
        "Name: st-aggrid\nSummary: a grid\n", "Name: St_Thing\n", "Name: plain\nSummary: A Streamlit helper\n",
        "Name: plain\nRequires-Dist: streamlit>=1.30\n", "Name: plain\nSummary: nothing of the kind\n",
        "Name: stats-thing\n")]
    dists = list(importlib.metadata.distributions()) + made
    answers = [(full(d), quick(d)) for d in dists]
    assert [a for a, _ in answers] == [b for _, b in answers]
    assert [a for a, _ in answers[-len(made):]] == [True, True, True, True, False, False]


def test_two_script_runs_take_turns_until_pandas_and_plotly_are_imported(support, monkeypatch):
    """Right after the server's start a page opened while the first still imports waits for it (two
    threads importing pandas at once can each get a half-initialised module); once they are imported
    whole, script runs go side by side."""
    started = threading.Event()

    def second():
        support.begin_script_run()
        started.set()
        support.end_script_run()

    monkeypatch.setattr(support, "_heavy_imported", lambda: False)
    support.begin_script_run()
    t = _in_thread(second)
    assert not started.wait(0.3), "a second script ran while the first could still be importing pandas"
    support.end_script_run()
    t.join(10)
    assert started.is_set()

    started.clear()
    monkeypatch.setattr(support, "_heavy_imported", lambda: True)
    support.begin_script_run()
    t = _in_thread(second)
    assert started.wait(5), "with pandas and plotly imported, script runs need not wait for each other"
    support.end_script_run()
    t.join(10)


def test_heavy_imported_reads_the_modules_state(support, monkeypatch):
    import sys
    import types

    fake = types.ModuleType("pandas")
    fake.__spec__ = types.SimpleNamespace(_initializing=True)
    monkeypatch.setitem(sys.modules, "pandas", fake)
    assert support._heavy_imported() is False  # half-initialised
    fake.__spec__._initializing = False
    import plotly.graph_objects  # noqa: F401
    assert support._heavy_imported() is True
