"""Drive the real dashboard: a Streamlit server on localhost and headless Chromium (selenium).

Used by tests/app/test_dashboard_e2e.py and benchmarks/bench_dashboard.py.  Chromium
and its driver come from Debian's packages (``chromium``, ``chromium-driver``),
installed by .ci/run; nothing is downloaded at run time.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "app" / "streamlit_app.py"
CHROMIUM = os.environ.get("LABKIT_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("LABKIT_CHROMEDRIVER", "/usr/bin/chromedriver")
#: the Upload page's two file pickers, by their widget keys (Streamlit marks a keyed widget's
#: container with the class ``st-key-<key>``); never "the first file input", whose order the page
#: does not promise
LOG_PICKER = ".st-key-log_upload input[type=file]"
CONFIG_PICKER = ".st-key-cfg_upload input[type=file]"
#: the column-map picker the Upload page shows once a log is staged
MAP_PICKER = ".st-key-map_upload input[type=file]"
#: the explorer's stage table drawn: the compact table inside the views' tabs (whose container carries
#: the tabs' key, ``view``; the table's own container the key ``stage_table_compact``)
STAGE_TABLE = ".st-key-view .st-key-stage_table_compact table"


def browser_available() -> bool:
    return Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def streamlit_server(data_dir, timeout=60.0, launcher=False, env=None, port=None):
    """Start ``streamlit run app/streamlit_app.py`` on 127.0.0.1 (``launcher``: ``app/launch.py``, as
    ``labkit dashboard`` starts it, with ``env`` added), on ``port`` (None: a free one); yield its URL;
    stop it."""
    port = port or free_port()
    env = dict(os.environ, LABKIT_DATA=str(data_dir), STREAMLIT_BROWSER_GATHER_USAGE_STATS="false", **(env or {}))
    log = tempfile.TemporaryFile()
    run = [str(APP.with_name("launch.py"))] if launcher else ["-m", "streamlit", "run", str(APP)]
    proc = subprocess.Popen(
        [sys.executable, *run, "--server.port", str(port), "--server.address",
         "127.0.0.1", "--server.headless", "true", "--browser.gatherUsageStats", "false",
         "--server.fileWatcherType", "none"],
        cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout
        while True:
            try:
                with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2) as r:
                    if r.read().strip() == b"ok":
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                log.seek(0)
                raise RuntimeError(f"streamlit did not start:\n{log.read().decode(errors='replace')[-3000:]}")
            time.sleep(0.3)
        try:
            yield url
        except Exception:  # a failed step: what the server said goes with the failure
            log.seek(0)
            print(f"--- streamlit's output (the last 4,000 characters):\n"
                  f"{log.read().decode(errors='replace')[-4000:]}", file=sys.stderr)
            raise
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@contextmanager
def chromium(width=1400, height=1800, download_dir=None, extra_args=()):
    """Headless Chromium through selenium, with the flags this sandbox needs (and ``extra_args``)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="labkit-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-dev-shm-usage", f"--user-data-dir={profile}", f"--window-size={width},{height}",
                *extra_args):
        opts.add_argument(arg)
    if download_dir:
        opts.add_experimental_option("prefs", {"download.default_directory": str(download_dir),
                                               "download.prompt_for_download": False})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    try:
        yield driver
    except Exception:
        _report_page(driver)
        raise
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _report_page(driver) -> None:
    """What the browser showed when a step failed: its address, its text and a screenshot (in
    :func:`screenshot_dir`, by default the temporary folder), written to stderr for pytest's report."""
    from selenium.webdriver.common.by import By

    try:
        shot = screenshot_dir(Path(tempfile.gettempdir()) / "labkit-e2e-failures") / f"failure-{time.time_ns()}.png"
        driver.save_screenshot(str(shot))
        body = driver.find_element(By.TAG_NAME, "body").text
        print(f"--- the page at {driver.current_url} (screenshot {shot}):\n{body[:4000]}", file=sys.stderr)
    except Exception as exc:  # noqa: BLE001 - the test's own failure is the one to report
        print(f"--- the page could not be read: {exc!r}", file=sys.stderr)


def upload_and_open_explorer(driver, url, log_path, timeout=120):
    """Upload ``log_path`` on the Upload page, process it, open the explorer.

    Returns ``{"process_s": ..., "explorer_s": ...}``: seconds from pressing
    "Process run" to the success message, and from clicking the explorer link
    to its stage table drawn, then its "Channels against time" view opened and every
    trace of that figure drawn. The channel view is left open.
    """
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    wait = WebDriverWait(driver, timeout)
    driver.get(url)
    pick_file(driver, LOG_PICKER, log_path, timeout)
    button = wait.until(EC.element_to_be_clickable((By.XPATH, "//button[.//p[text()='Process run']]")))
    t0 = time.perf_counter()
    button.click()
    wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(),'Processed ')]")))
    process_s = time.perf_counter() - t0
    link = wait.until(EC.element_to_be_clickable((By.XPATH, "//a[.//*[contains(text(),'Open the run explorer')]]")))
    t0 = time.perf_counter()
    link.click()
    wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, STAGE_TABLE)))
    open_view(driver, "Channels against time", timeout)
    wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer .trace")) >= 7)
    explorer_s = time.perf_counter() - t0
    return {"process_s": process_s, "explorer_s": explorer_s}


def wait_until_idle(driver, timeout=120, settle=0.5):
    """Wait until the page is connected to its server and no script run is under way or asked for
    (the ``data-test-script-state`` and ``data-test-connection-state`` the Streamlit frontend keeps on
    its root element), and has stayed so for ``settle`` seconds."""
    from selenium.webdriver.support.ui import WebDriverWait

    state = ("var a = document.querySelector(\"[data-testid='stApp']\");"
             "return a ? [a.getAttribute('data-test-script-state'), a.getAttribute('data-test-connection-state')]"
             " : [null, null];")
    idle_since = [None]

    def settled(d):
        script, connection = d.execute_script(state)
        if script != "notRunning" or connection != "CONNECTED":
            idle_since[0] = None
            return False
        idle_since[0] = idle_since[0] or time.monotonic()
        return time.monotonic() - idle_since[0] >= settle

    WebDriverWait(driver, timeout, poll_frequency=0.1).until(settled)


def pick_file(driver, picker, path, timeout=180):
    """Choose ``path`` in the file picker ``picker`` (:data:`LOG_PICKER`, :data:`CONFIG_PICKER` or :data:`MAP_PICKER`) once the
    page is idle, and wait until the picker lists it by name: one upload at a time, as a person makes them.

    Streamlit answers a chosen file with the URLs to upload it to; a script run that starts before that
    answer has left the server's queue clears it (``ForwardMsgQueue.clear`` keeps only lifecycle
    messages), and the picker then waits for ever.  So the file is given only when no run is under way,
    and given again (the input emptied first: Chromium fires no change event for the same file twice)
    when the picker does not list it within 30 s.
    """
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    chip = (By.CSS_SELECTOR, f"{picker.split()[0]} [data-testid='stFileChipName'][title={Path(path).name!r}]")
    deadline = time.monotonic() + timeout
    while True:
        wait_until_idle(driver, max(1.0, deadline - time.monotonic()))
        box = WebDriverWait(driver, max(1.0, deadline - time.monotonic())).until(
            EC.presence_of_element_located((By.CSS_SELECTOR, picker)))
        driver.execute_script("arguments[0].value = '';", box)
        box.send_keys(str(path))
        try:
            WebDriverWait(driver, max(1.0, min(30.0, deadline - time.monotonic()))).until(
                EC.presence_of_element_located(chip))
            return
        except TimeoutException:
            if time.monotonic() >= deadline:
                raise


def click(driver, locator, timeout=120):
    """Click the element at ``locator`` once it is clickable, again while another element (the page
    still being drawn) would receive the click."""
    from selenium.common.exceptions import ElementClickInterceptedException, StaleElementReferenceException
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    deadline = time.monotonic() + timeout
    while True:
        try:
            WebDriverWait(driver, max(1.0, deadline - time.monotonic())).until(
                EC.element_to_be_clickable(locator)).click()
            return
        except (ElementClickInterceptedException, StaleElementReferenceException):
            if time.monotonic() >= deadline:
                raise
            time.sleep(0.5)


def open_view(driver, label, timeout=120):
    """Click the explorer's view (tab) ``label`` and wait until it is the selected one."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    tab = f"//*[@role='tab'][.//*[text()={label!r}]]"
    wait = WebDriverWait(driver, timeout, poll_frequency=0.05)
    wait.until(EC.element_to_be_clickable((By.XPATH, tab))).click()
    wait.until(lambda d: d.find_element(By.XPATH, tab).get_attribute("aria-selected") == "true")


def screenshot_dir(default) -> Path:
    """Where the browser tests save their screenshots: ``$LABKIT_SCREENSHOTS`` (CI keeps it as an artefact),
    else ``default`` (pytest's tmp_path); created."""
    folder = Path(os.environ.get("LABKIT_SCREENSHOTS") or default)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def open_page(driver, title, timeout=120):
    """Click the sidebar's navigation link of the page titled ``title`` (the session is kept)."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    wait = WebDriverWait(driver, timeout)
    wait.until(EC.element_to_be_clickable((
        By.XPATH, f"//a[@data-testid='stSidebarNavLink' and contains(., {title!r})]"))).click()


def choose(driver, label, option, timeout=120):
    """Pick ``option`` (its shown text) in the selectbox or multiselect labelled ``label``."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    wait = WebDriverWait(driver, timeout)
    box = wait.until(EC.element_to_be_clickable((
        By.XPATH, f"//div[(@data-testid='stSelectbox' or @data-testid='stMultiSelect') and "
                  f".//label[contains(., {label!r})]]//input")))
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'});", box)
    box.click()
    box.send_keys(option)
    wait.until(EC.element_to_be_clickable((By.XPATH, f"//*[@role='option' and contains(., {option!r})]"))).click()
    box.send_keys(Keys.ESCAPE)


def wait_for_text(driver, text, timeout=120):
    """The first element whose own text contains ``text``, once it is there."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout).until(
        EC.presence_of_element_located((By.XPATH, f"//*[contains(text(), {text!r})]")))
