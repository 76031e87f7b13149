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
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    downloads = tmp_path / "downloads"
    downloads.mkdir()
    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium(download_dir=downloads) as driver:
        timings = dd.upload_and_open_explorer(driver, url, dd.ROOT / "sample_data" / "synthetic_run.tsv.gz")
        page = driver.find_element(By.TAG_NAME, "body").text  # the channel view is open
        assert "Run explorer: synthetic_run.tsv.gz" in page and "SYNTHETIC DATA" in page
        assert "QC: all 15 checks passed" in page  # the verdict strip, above the views
        traces = driver.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer .trace")
        assert len(traces) >= 7
        assert "Traceback" not in page
        dd.open_view(driver, "Stages")
        dd.wait_for_text(driver, "6 holds from 89,953 records")
        wait = WebDriverWait(driver, 180)
        wait.until(lambda d: not d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot"))  # only the open view is drawn
        # validation against the bundled DEM results, then the report built on download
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
        wait = WebDriverWait(driver, 180)
        dd.pick_file(driver, dd.LOG_PICKER, bad)
        wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(),'binary data, not a text log')]")))
        body = driver.find_element(By.TAG_NAME, "body").text
        assert "Traceback" not in body and "notalog.csv" in body


def test_a_link_opens_the_explorer_and_names_its_view(tmp_path):
    """``/explorer?run=sample`` opens the explorer itself (no "page not found" on the way), the address then names
    the run's catalog id, and a link with ``&view=`` opens that view."""
    assert dd.browser_available()
    from urllib.parse import parse_qs, urlparse

    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium() as driver:
        wait = WebDriverWait(driver, 180)
        driver.get(f"{url}/explorer?run=sample")
        dd.wait_for_text(driver, "holds from 89,953 records")  # the Stages view, the one a link opens
        wait.until(lambda d: parse_qs(urlparse(d.current_url).query).get("run") == ["1"])
        assert urlparse(driver.current_url).path == "/explorer"
        assert not driver.find_elements(By.CSS_SELECTOR, "[data-testid='stDialog']")
        dd.open_view(driver, "Against closure stress")
        wait.until(lambda d: parse_qs(urlparse(d.current_url).query).get("view") == ["Against closure stress"])
        link = driver.current_url.replace("Against+closure+stress", "Channels+against+time")
        driver.get(link)  # a new session from a link that names a view
        wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer .trace")) >= 7)
        assert driver.find_element(By.XPATH, "//*[@role='tab'][@aria-selected='true']").text == "Channels against time"
        body = driver.find_element(By.TAG_NAME, "body").text
        assert "Traceback" not in body and "holds from 89,953 records" not in body
        assert not driver.find_elements(By.CSS_SELECTOR, "[data-testid='stDialog']")


def test_table7_with_its_configuration_gives_the_cli_permeability(tmp_path):
    """In the browser: the run configuration's iso-table wins, so the explorer shows the CLI's k."""
    assert dd.browser_available()
    import pandas as pd
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    from labkit.config import load_config
    from labkit.present.numbers import fmt_sig
    from labkit.runfolder.process import process_file

    log, cfg = dd.ROOT / "sample_data" / "table7_lab_export.txt", dd.ROOT / "sample_data" / "table7_run.toml"
    _, cli_out = process_file(log, config=load_config(cfg), out_dir=tmp_path / "cli")
    k_cli = pd.read_csv(cli_out / "stages.csv")["permeability_D"].tolist()
    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium() as driver:
        wait = WebDriverWait(driver, 180)
        driver.get(url)
        dd.pick_file(driver, dd.CONFIG_PICKER, cfg)
        dd.pick_file(driver, dd.LOG_PICKER, log)
        wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(), 'from table7_run.toml')]")))
        wait.until(EC.element_to_be_clickable((By.XPATH, "//button[.//p[text()='Process run']]"))).click()
        done = wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(),'Processed ')]"))).text
        assert "viscosity iso-table" in done
        wait.until(EC.element_to_be_clickable((By.XPATH, "//a[.//*[contains(text(),'Open the run explorer')]]"))).click()
        # the explorer's own stage table (the Upload page shows one too, until the explorer replaces it)
        wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, dd.STAGE_TABLE)))
        dd.wait_for_text(driver, "over the whole of each hold")  # the averaging rule of skip_start = "0 h"
        assert "Traceback" not in driver.find_element(By.TAG_NAME, "body").text
    derived = next((tmp_path / "data" / "derived").rglob("stages.csv"))
    assert pd.read_csv(derived)["permeability_D"].tolist() == k_cli  # the CLI's 547 D, not auto's 532 D
    assert fmt_sig(k_cli[0], 3) == "547"


def test_verdict_strip_compare_table_and_product_view(tmp_path):
    """One server, one browser: a catalog run's verdict strip on the explorer, two catalog runs side by side
    on the Catalog page, and the product view; a screenshot of each (``$LABKIT_SCREENSHOTS`` or tmp_path)."""
    assert dd.browser_available()
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from labkit.catalog import Catalog, reprocess
    from synthetic_logs import small_log

    shots = dd.screenshot_dir(tmp_path / "screenshots")
    data = tmp_path / "data"
    with Catalog(data) as cat:
        for i, loading in enumerate(["2 lb/ft**2", "1 lb/ft**2"]):  # two lots at 250 °F (121.1 °C)
            cat.add(small_log(tmp_path / f"lot{i}.tsv", 30 + i),
                    meta={"proppant": "P", "mesh": "20/40", "concentration": loading})
    assert reprocess(data).line() == "processed 2, skipped 0, failed 0"
    with dd.streamlit_server(data) as url, dd.chromium() as driver:
        wait = WebDriverWait(driver, 120)
        driver.get(url)
        dd.open_page(driver, "Catalog")
        dd.click(driver, (By.XPATH, "(//button[.//p[text()='Open in the explorer']])[1]"))
        strip = wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, ".st-key-verdict_qc"))[0]
        wait.until(lambda _: "QC" in strip.text)
        stages = driver.find_element(By.CSS_SELECTOR, ".st-key-verdict_stages").text
        uncertainty = driver.find_element(By.CSS_SELECTOR, ".st-key-verdict_uncertainty").text
        assert strip.text.startswith(("✓ QC", "✗ QC")) and "Stages: 2 holds" in stages
        assert "Uncertainty: u(k)/k" in uncertainty and "(k = 1)" in uncertainty
        driver.save_screenshot(str(shots / "explorer_verdicts.png"))

        dd.open_page(driver, "Catalog")
        dd.choose(driver, "Runs to compare", "1: lot0.tsv")
        dd.choose(driver, "Runs to compare", "2: lot1.tsv")
        header = dd.wait_for_text(driver, "Side by side (conductivity)")
        dd.wait_for_text(driver, "✓ when |d| ≤ 2 u_d")
        driver.execute_script("arguments[0].scrollIntoView({block: 'start'});", header)
        # the compare tables, compact first (static tables) or whole (data grids)
        wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "[data-testid='stDataFrame'], "
                                                                  "[data-testid='stTable']")) >= 4)
        body = driver.find_element(By.TAG_NAME, "body").text
        assert "Traceback" not in body and "side_by_side.csv" in body
        driver.save_screenshot(str(shots / "compare_side_by_side.png"))

        dd.open_page(driver, "Product")
        dd.choose(driver, "Proppant (name, mesh)", "P 20/40")
        dd.wait_for_text(driver, "Lot-to-lot spread (normalised runs)")
        wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer .trace")) >= 2)
        body = driver.find_element(By.TAG_NAME, "body").text
        assert "2 catalog runs" in body and "Traceback" not in body
        driver.save_screenshot(str(shots / "product_view.png"))
    assert {p.name for p in shots.iterdir()} >= {"explorer_verdicts.png", "compare_side_by_side.png",
                                                  "product_view.png"}
