"""Fixtures shared by the whole suite; the helper modules beside this file (``pg``,
``dashboard_driver``, ``cli_runner``, ``repo_paths``, ``synthetic_logs``, ``ingest_corpus``) are
importable from every test folder (``pythonpath`` in pyproject.toml).

The suite writes only under pytest's ``tmp_path`` folders and a temporary home of its own, set
here before anything imports labkit (subprocesses, the CLI and the dashboard, inherit it): ``HOME``
and the XDG folders, labkit's cache (``LABKIT_CACHE_DIR``, pint's cache inside it), labkit's
data folder (``LABKIT_DATA``, no ``./labkit-data``) and Hypothesis' storage (no ``./.hypothesis``;
its example database is off). ``tests/test_no_trace.py`` checks it.
"""
import os
import shutil
import sys
import tempfile
from pathlib import Path

#: the session's own home, removed when the session ends
SESSION_HOME = Path(tempfile.mkdtemp(prefix="labkit-tests-home-"))
os.environ.update(
    HOME=str(SESSION_HOME),
    XDG_CACHE_HOME=str(SESSION_HOME / ".cache"),
    XDG_CONFIG_HOME=str(SESSION_HOME / ".config"),
    XDG_DATA_HOME=str(SESSION_HOME / ".local" / "share"),
    LABKIT_CACHE_DIR=str(SESSION_HOME / "labkit-cache"),
    LABKIT_DATA=str(SESSION_HOME / "labkit-data"),
    HYPOTHESIS_STORAGE_DIRECTORY=str(SESSION_HOME / "hypothesis"),
)
os.environ.pop("LABKIT_SETTINGS", None)  # the display settings file: the user's own is not read


def _share_generated_kernels():
    """The session's processes keep the generated lattice-Boltzmann kernels in one folder: labkit's
    ``lbm-kernels`` and pystencils' cache (its compiled modules and lbmpy's equilibrium moments) of every
    pytest-xdist worker are links into the folder of the process that started the workers. Generating
    and compiling a kernel costs ~8 s of CPU; without this every worker does it again. Both caches are
    safe to share between processes: labkit writes a kernel to a temporary file and renames it,
    pystencils compiles under a lock file, joblib writes its entries atomically."""
    shared = os.environ.get("LABKIT_TESTS_SHARED_KERNELS") if os.environ.get("PYTEST_XDIST_WORKER") else None
    if shared is None:  # the session's first process: the folder is its own, removed with its home
        shared = str(SESSION_HOME / "shared-kernels")
        os.environ["LABKIT_TESTS_SHARED_KERNELS"] = shared
    for link, target in ((SESSION_HOME / "labkit-cache" / "lbm-kernels", Path(shared, "lbm-kernels")),
                         (SESSION_HOME / ".cache" / "pystencils", Path(shared, "pystencils"))):
        target.mkdir(parents=True, exist_ok=True)
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(target, target_is_directory=True)


_share_generated_kernels()

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

from cli_runner import run_in_process  # noqa: E402
from repo_paths import SAMPLE  # noqa: E402

#: this file and tests/app/conftest.py are fixtures, not test modules: ``--doctest-modules`` (pyproject.toml)
#: would import both as a module named ``conftest``
collect_ignore = ["conftest.py", "app/conftest.py"]

settings.register_profile("labkit-tests", database=None)
settings.load_profile("labkit-tests")


def pytest_unconfigure(config):
    shutil.rmtree(SESSION_HOME, ignore_errors=True)


def pytest_collection_finish(session):
    """Once the test modules are imported: where they use Streamlit's AppTest, its scan for installed
    components is made once a session (:func:`_scan_components_once`)."""
    if "streamlit.testing.v1" in sys.modules:
        _scan_components_once()


def _scan_components_once():
    """Every new AppTest's first run scans the metadata of every installed distribution for Streamlit
    components (``streamlit.components.v2.manifest_scanner.scan_component_manifests``, ~1 s on a
    loaded 2-core machine, against ~0.1 s for the app's landing page). The installed distributions
    do not change during a session, so the first scan's result (manifests and package folders) is
    handed to every later AppTest, which still registers each manifest in its own registry."""
    try:
        from streamlit.components.v2 import manifest_scanner
    except ImportError:  # a Streamlit without v2 components: nothing to share
        return
    scan = manifest_scanner.scan_component_manifests
    if getattr(scan, "labkit_tests_once", False):
        return
    found: list = []

    def scan_once(max_workers=None):
        if not found:
            found.append(tuple(scan(max_workers)))
        return list(found[0])

    scan_once.labkit_tests_once = True
    manifest_scanner.scan_component_manifests = scan_once


def pytest_collection_modifyitems(items):
    """Mark ``pg`` every test that needs the throwaway PostgreSQL server through ``pg_server``
    (the PostgreSQL half of the ``backend`` fixture is marked where it is defined, in pg.py)."""
    for item in items:
        if "pg_server" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.pg)


@pytest.fixture
def sample_dir():
    return SAMPLE


@pytest.fixture
def cli():
    """``cli(*args, env=None, cwd=None, timeout=None, check=False)``: ``labkit ARGS`` run by
    :func:`labkit.cli.main` in this interpreter; a CompletedProcess (returncode, stdout, stderr)."""
    return run_in_process


@pytest.fixture
def write(tmp_path):
    """write(name, text, encoding='utf-8') -> path of a new file in tmp_path."""

    def _write(name, text, encoding="utf-8", raw=None):
        p = tmp_path / name
        if raw is not None:
            p.write_bytes(raw)
        else:
            p.write_bytes(text.encode(encoding))
        return p

    return _write
