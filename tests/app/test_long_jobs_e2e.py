"""End to end: an LBM job on the real dashboard (headless Chromium) shows its predicted time and its
progress, Cancel ends its process, and a job whose browser tab closes is stopped by the server."""
import os
import time
from pathlib import Path

import pytest

import dashboard_driver as dd

pytestmark = pytest.mark.e2e

if os.environ.get("LABKIT_SKIP_BROWSER") == "1":  # explicit opt-out only; reported by pytest -ra
    pytest.skip("LABKIT_SKIP_BROWSER=1: browser test skipped on request", allow_module_level=True)


def workers() -> set:
    """Process ids of every job worker (``python -m labkit.workflows.jobs``) running on this machine for
    this checkout's interpreter, zombies left out."""
    found = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
            state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if b"labkit.workflows.jobs" in cmd and state not in ("Z", "X"):
            found.add(int(proc.name))
    return found


def until(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.2)
    return predicate()


def start_lbm(driver, url):
    """Open the Validation page on the bundled sample, pick LBM at 3 voxels per diameter on the bundled
    packing without the study, press Compute; the new worker's pid."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    wait = WebDriverWait(driver, 240)
    driver.get(f"{url}/validation?run=sample")
    tab = "//*[@role='tab'][.//*[text()='Permeability from a DEM packing']]"
    wait.until(EC.element_to_be_clickable((By.XPATH, tab))).click()
    wait.until(EC.element_to_be_clickable((By.XPATH, "//label[.//*[contains(text(),'use the bundled synthetic DEM "
                                                     "packing')]]"))).click()
    dd.choose(driver, "Method", "lbm")
    box = wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, ".st-key-dem_resolution_lbm input")))
    box.send_keys("\b" * 8 + "3\n")
    wait.until(EC.element_to_be_clickable((By.XPATH, "//label[.//*[contains(text(),'resolution study')]]"))).click()
    dd.wait_for_text(driver, "5 closure stresses x 1 resolution")
    assert "Predicted run time: about" in driver.find_element(By.TAG_NAME, "body").text
    before = workers()
    wait.until(EC.element_to_be_clickable((By.CSS_SELECTOR, ".st-key-dem_compute button"))).click()
    dd.wait_for_text(driver, "Running in the background")  # the job's caption, once the click has run the page
    dd.wait_for_text(driver, "predicted")  # the progress bar's text: done, elapsed, "of about ... predicted"
    assert until(lambda: workers() - before, 30)
    return (workers() - before).pop()


def test_cancel_and_a_closed_tab_stop_the_lbm_job(tmp_path):
    assert dd.browser_available()
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    shots = dd.screenshot_dir(tmp_path)
    # a job outlives its closed tab by LABKIT_JOB_OWNER_TIMEOUT (20 s by default; 5 s here)
    with dd.streamlit_server(tmp_path / "data", env={"LABKIT_JOB_OWNER_TIMEOUT": "5"}) as url:
        with dd.chromium(width=1280, height=900) as driver:
            pid = start_lbm(driver, url)
            body = driver.find_element(By.TAG_NAME, "body").text
            assert "Running in the background: the lbm permeability" in body and "Traceback" not in body
            driver.save_screenshot(str(shots / "long_job_running.png"))
            WebDriverWait(driver, 60).until(EC.element_to_be_clickable(
                (By.CSS_SELECTOR, ".st-key-dem_permeability_cancel button"))).click()
            t0 = time.monotonic()
            assert until(lambda: pid not in workers(), 10), "the worker still runs 10 s after Cancel"
            print(f"worker gone {time.monotonic() - t0:.1f} s after Cancel")
            dd.wait_for_text(driver, "Cancelled after ")
            driver.save_screenshot(str(shots / "long_job_cancelled.png"))
            pid = start_lbm(driver, url)
        # the browser has gone: the session is no longer active, the server stops the job
        t0 = time.monotonic()
        assert until(lambda: pid not in workers(), 45), "the job outlived its closed browser tab by 45 s"
        print(f"worker gone {time.monotonic() - t0:.1f} s after the browser closed")
