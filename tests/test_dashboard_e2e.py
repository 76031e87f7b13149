"""End to end: the real dashboard in headless Chromium, the full sample log uploaded through the page."""
import os

import pytest

import dashboard_driver as dd

pytestmark = pytest.mark.e2e

if os.environ.get("LABKIT_SKIP_BROWSER") == "1":  # explicit opt-out only; reported by pytest -ra
    pytest.skip("LABKIT_SKIP_BROWSER=1: browser test skipped on request", allow_module_level=True)


def test_upload_full_sample_log_shows_stage_table_and_plot(tmp_path):
    assert dd.browser_available(), (
        f"headless Chromium not found ({dd.CHROMIUM}, {dd.CHROMEDRIVER}): install Debian's chromium and "
        "chromium-driver (.ci/run does), or set LABKIT_SKIP_BROWSER=1 to skip on purpose")
    from selenium.webdriver.common.by import By

    downloads = tmp_path / "downloads"
    downloads.mkdir()
    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium(download_dir=downloads) as driver:
        timings = dd.upload_and_open_explorer(driver, url, dd.ROOT / "sample_data" / "synthetic_run.tsv.gz")
        page = driver.find_element(By.TAG_NAME, "body").text
        assert "Run explorer: synthetic_run.tsv.gz" in page
        assert "6 holds from 89,953 records" in page
        assert driver.find_elements(By.CSS_SELECTOR, "[data-testid='stDataFrame']")
        traces = driver.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer .trace")
        assert len(traces) >= 7
        assert "Traceback" not in page
        # validation against the bundled DEM results, then the report built on download
        from selenium.webdriver.support import expected_conditions as EC
        from selenium.webdriver.support.ui import WebDriverWait

        wait = WebDriverWait(driver, 60)
        wait.until(EC.element_to_be_clickable((By.XPATH, "//a[contains(., 'Validation')]"))).click()
        wait.until(EC.element_to_be_clickable((By.XPATH, "//label[contains(., 'thesis-dem')]"))).click()
        wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(), 'PASS against thesis-dem')]")))
        wait.until(EC.element_to_be_clickable((By.XPATH, "//button[contains(., 'report.html')]"))).click()
        report = downloads / "report.html"
        wait.until(lambda _: report.exists() and report.stat().st_size > 1_000_000)
        html = report.read_text(encoding="utf-8")
        assert "Validation of synthetic_run.tsv.gz against thesis-dem" in html and "PASS" in html
    # the upload was stored once, read-only, under its hash inside the data folder
    stored = list((tmp_path / "data" / "raw").rglob("synthetic_run.tsv.gz"))
    assert len(stored) == 1 and stored[0].stat().st_mode & 0o222 == 0
    assert timings["explorer_s"] > 0


def test_bad_upload_shows_a_message_not_a_crash(tmp_path):
    assert dd.browser_available()
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    bad = tmp_path / "notalog.csv"
    bad.write_bytes(b"\x00\x01binary garbage" * 50)
    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium() as driver:
        driver.get(url)
        wait = WebDriverWait(driver, 60)
        wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, "input[type=file]"))).send_keys(str(bad))
        wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(),'binary data, not a text log')]")))
        body = driver.find_element(By.TAG_NAME, "body").text
        assert "Traceback" not in body and "notalog.csv" in body
