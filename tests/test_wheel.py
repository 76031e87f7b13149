"""The dashboard is part of the package: build the wheel, install it into a fresh venv, start it headless.

How it stays fast and offline-safe, and still honest:
- the wheel is built by ``pip wheel --no-deps`` (setuptools comes from pip's cache or configured index);
- the fresh venv gets the wheel alone (``pip install --no-deps --no-index``); its third-party
  dependencies (streamlit, pandas, ...) are borrowed from the test venv by ``.pth`` lines naming
  that venv's site-packages (and the base interpreter's, for a venv made with
  ``--system-site-packages``). A plain path line appends the folder to ``sys.path`` without running
  that folder's own ``.pth`` files, so the test venv's *editable* labkit finder is never activated:
  the test asserts that ``labkit`` and its app are imported from the fresh venv, and it runs
  from an empty folder, not the checkout.
"""
import os
import site as site_module
import subprocess
import sys
import sysconfig
import textwrap
import time
import urllib.request
from pathlib import Path

import pytest

import dashboard_driver as dd

ROOT = Path(__file__).resolve().parents[1]

# builds a wheel, installs it in a fresh venv and starts its dashboard
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    wheels = tmp / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr[-3000:]
    wheel = next(wheels.glob("labkit-*.whl"))
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # the test venv's own site-packages, and the base interpreter's where that venv sees them as well
    borrowed = [sysconfig.get_paths()["purelib"]] + [p for p in site_module.getsitepackages() if p in sys.path]
    (site / "_labkit_test_deps.pth").write_text("".join(f"{p}\n" for p in dict.fromkeys(borrowed)),
                                               encoding="utf-8")
    install = subprocess.run([py, "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)],
                             capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr[-3000:]
    return venv, wheel, tmp


def test_wheel_ships_the_app_and_the_sample_run(fresh_venv):
    import zipfile

    _, wheel, _ = fresh_venv
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("labkit/app/streamlit_app.py", "labkit/app/launch.py", "labkit/app/support.py",
                   "labkit/app/views/explorer.py",
                   "labkit/sample_data/synthetic_run.tsv.gz", "labkit/sample_data/synthetic_run.toml",
                   "labkit/schemas/run_config.schema.json"):
        assert needed in names, needed


def test_installed_labkit_is_the_wheel_not_the_checkout(fresh_venv):
    venv, _, tmp = fresh_venv
    work = tmp / "elsewhere"
    work.mkdir(exist_ok=True)
    probe = subprocess.run([venv / "bin" / "python", "-c",
                            "import labkit, labkit.cli.dashboard as d; print(labkit.__file__); print(d.app_path())"],
                           capture_output=True, text=True, cwd=work, check=True)
    lib, app = probe.stdout.split()
    assert lib.startswith(str(venv)) and app.startswith(str(venv)), probe.stdout
    assert Path(app).name == "streamlit_app.py" and not app.startswith(str(ROOT))


def test_installed_dashboard_starts_headless_with_the_sample(fresh_venv):
    venv, _, tmp = fresh_venv
    work = tmp / "anywhere"
    work.mkdir(exist_ok=True)
    port = dd.free_port()
    env = dict(os.environ, LABKIT_DATA=str(work / "data"), LABKIT_SETTINGS=str(work / "settings.toml"))
    log = (work / "server.log").open("wb")
    proc = subprocess.Popen([venv / "bin" / "labkit", "dashboard", "--sample", "--port", str(port)], cwd=work,
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health", timeout=2) as r:
                    if r.read().strip() == b"ok":
                        break
            except OSError:
                pass
            assert proc.poll() is None and time.monotonic() < deadline, (work / "server.log").read_text()
            time.sleep(0.3)
        # one page rendered: the installed app, run as the server runs it, opens on the sample's explorer
        render = textwrap.dedent("""
            import os
            from streamlit.testing.v1 import AppTest
            import labkit.cli.dashboard as d
            os.environ["LABKIT_PRELOAD_SAMPLE"] = "1"
            at = AppTest.from_file(str(d.app_path()), default_timeout=120)
            at.query_params["view"] = "Channels against time"  # the explorer's tab with the channel figure
            at.run()
            assert not at.exception, at.exception
            print(at.title[0].value)
            print(len([c for c in at.get("plotly_chart") if c.key == "explorer_chart"]))
        """)
        page = subprocess.run([venv / "bin" / "python", "-c", render], capture_output=True, text=True, cwd=work,
                              env=env, timeout=180)
        assert page.returncode == 0, page.stderr[-3000:]
        title, charts = page.stdout.split("\n")[-3:-1]
        assert title.replace("\\", "") == "Run explorer: synthetic_run.tsv.gz" and charts == "1"
    finally:
        os.killpg(proc.pid, 15)
        proc.wait(timeout=20)
        log.close()
