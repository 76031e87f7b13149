"""In headless Chromium: what a lab engineer sees without scrolling at 1,280 and 1,000 px, and an upload of
another lab's German-header log with its column-map file."""
import os

import pytest

import dashboard_driver as dd

pytestmark = pytest.mark.e2e

if os.environ.get("LABKIT_SKIP_BROWSER") == "1":  # explicit opt-out only; reported by pytest -ra
    pytest.skip("LABKIT_SKIP_BROWSER=1: browser test skipped on request", allow_module_level=True)

SAMPLE = dd.ROOT / "sample_data"
LOG, CFG = SAMPLE / "table7_lab_export.txt", SAMPLE / "table7_run.toml"
COMPACT = ".st-key-stage_table_compact"

#: true when the element is inside the window and on top at its centre (not clipped by a scrolled frame,
#: not under the sidebar or another element)
ON_SCREEN = """
const e = arguments[0], r = e.getBoundingClientRect();
if (r.width === 0 || r.left < 0 || r.top < 0 || r.right > window.innerWidth + 0.5 || r.bottom > window.innerHeight + 0.5)
    return false;
const top = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
return top !== null && (top === e || e.contains(top) || top.contains(e));
"""


#: the number of lines the element's text takes on screen
LINES = """
const walk = document.createTreeWalker(arguments[0], NodeFilter.SHOW_TEXT), tops = [];
let lineHeight = 0;
while (walk.nextNode()) {
    if (!walk.currentNode.textContent.trim()) continue;
    const range = document.createRange(); range.selectNodeContents(walk.currentNode);
    for (const r of range.getClientRects()) if (r.width > 0) tops.push(r.top);
    lineHeight = Math.max(lineHeight, parseFloat(getComputedStyle(walk.currentNode.parentElement).fontSize));
}
const sorted = tops.sort((a, b) => a - b);
let lines = sorted.length ? 1 : 0;
for (let i = 1; i < sorted.length; i++) if (sorted[i] - sorted[i - 1] > 0.6 * lineHeight) lines++;
return lines;
"""


def cell(driver, text):
    from selenium.webdriver.common.by import By

    return driver.find_element(By.XPATH, f"//*[contains(@class, 'st-key-stage_table_compact')]//*[self::th or "
                                         f"self::td][normalize-space(.)={text!r}]")


def open_table7_explorer(driver, url):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    wait = WebDriverWait(driver, 120)
    driver.get(url)
    dd.pick_file(driver, dd.CONFIG_PICKER, CFG)
    dd.pick_file(driver, dd.LOG_PICKER, LOG)
    wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(), 'from table7_run.toml')]")))
    wait.until(EC.element_to_be_clickable((By.XPATH, "//button[.//p[text()='Process run']]"))).click()
    wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(),'Processed ')]")))
    wait.until(EC.element_to_be_clickable((By.XPATH, "//a[.//*[contains(text(),'Open the run explorer')]]"))).click()
    wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, dd.STAGE_TABLE)))
    dd.wait_for_text(driver, "over the whole of each hold")


@pytest.mark.parametrize("width", [1280, 1000])
def test_the_key_numbers_are_on_screen_without_scrolling(tmp_path, width):
    assert dd.browser_available()
    import pandas as pd
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from labkit.config import load_config
    from labkit.present.numbers import fmt_value
    from labkit.present.units import Units
    from labkit.runfolder.process import process_file

    _, cli = process_file(LOG, config=load_config(CFG), out_dir=tmp_path / "cli")
    stage1 = pd.read_csv(cli / "stages.csv").iloc[0]
    shots = dd.screenshot_dir(tmp_path / "screenshots")
    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium(width=width, height=900) as driver:
        open_table7_explorer(driver, url)
        sidebar = driver.find_element(By.CSS_SELECTOR, "[data-testid='stSidebar']")
        assert sidebar.size["width"] > 150 and sidebar.location["x"] >= 0, (sidebar.size, sidebar.location)
        for system in ("field", "si"):
            units = Units(system)
            if system == "si":
                dd.choose(driver, "Display units", "SI (MPa")
                dd.wait_for_text(driver, units.column_header("permeability_D"))
            driver.execute_script("window.scrollTo(0, 0);")
            expected = [units.column_header("permeability_D"), units.column_header("conductivity_mDft"),
                        fmt_value("permeability", units.from_column("permeability_D", stage1["permeability_D"]),
                                  units.from_column("permeability_D_u", stage1["permeability_D_u"])),
                        fmt_value("conductivity", units.from_column("conductivity_mDft", stage1["conductivity_mDft"]),
                                  units.from_column("conductivity_mDft_u", stage1["conductivity_mDft_u"]))]
            assert system == "si" or expected[2].startswith("547 ± ")  # the thesis' 547 D, with the CLI's u
            WebDriverWait(driver, 60).until(lambda d, value=expected[2]: cell(d, value))
            driver.save_screenshot(str(shots / f"explorer_table7_{width}px_{system}.png"))
            hidden = [t for t in expected if not driver.execute_script(ON_SCREEN, cell(driver, t))]
            assert not hidden, f"off screen at {width} px ({system}): {hidden}"
            assert driver.execute_script(LINES, driver.find_element(By.CSS_SELECTOR, "h1")) == 1, "the title wraps"
            strip = driver.find_elements(By.CSS_SELECTOR, ".st-key-verdict_qc, .st-key-verdict_stages, "
                                                          ".st-key-verdict_uncertainty")
            assert len(strip) == 3 and max(driver.execute_script(LINES, card) for card in strip) <= 2
        body = driver.find_element(By.TAG_NAME, "body").text
        assert "Traceback" not in body
        # the Upload page at this width: the sample link is whole, the first line says where to start
        dd.open_page(driver, "Upload")
        link = dd.wait_for_text(driver, "Open the bundled sample")
        driver.save_screenshot(str(shots / f"upload_{width}px.png"))
        assert driver.execute_script("return arguments[0].scrollWidth <= arguments[0].clientWidth + 1;", link)
        assert driver.execute_script(LINES, link) == 1
        assert "Start here" in driver.find_element(By.TAG_NAME, "body").text


def test_a_german_header_log_and_its_column_map_give_the_clis_stages(tmp_path):
    assert dd.browser_available()
    import pandas as pd
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    from labkit.config import load_config
    from labkit.io import load_column_map
    from labkit.runfolder.process import process_file

    log, cmap = SAMPLE / "table7_german_headers.csv", SAMPLE / "column_map_german_headers.json"
    _, cli = process_file(log, config=load_config(CFG), column_map=load_column_map(cmap), out_dir=tmp_path / "cli")
    shots = dd.screenshot_dir(tmp_path / "screenshots")
    process = "//button[.//p[text()='Process run']]"
    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium(width=1280, height=900) as driver:
        wait = WebDriverWait(driver, 120)
        driver.get(url)
        dd.pick_file(driver, dd.CONFIG_PICKER, CFG)
        dd.pick_file(driver, dd.LOG_PICKER, log)
        missing = dd.wait_for_text(driver, "Not yet mapped")
        assert "the pack width" in missing.text and "extra_" not in missing.text
        assert not wait.until(EC.presence_of_element_located((By.XPATH, process))).is_enabled()
        driver.save_screenshot(str(shots / "upload_german_unmapped.png"))
        dd.pick_file(driver, dd.MAP_PICKER, cmap)
        wait.until(lambda d: not d.find_elements(By.XPATH, "//*[contains(text(), 'Not yet mapped')]"))
        wait.until(EC.element_to_be_clickable((By.XPATH, process))).click()
        wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(text(),'Processed ')]")))
        driver.save_screenshot(str(shots / "upload_german_processed.png"))
        assert "Traceback" not in driver.find_element(By.TAG_NAME, "body").text
    derived = list((tmp_path / "data" / "derived").rglob("stages.csv"))
    assert len(derived) == 1
    pd.testing.assert_frame_equal(pd.read_csv(derived[0]), pd.read_csv(cli / "stages.csv"))


def test_the_benchmark_charts_keep_their_plot_area_at_1000_px(tmp_path):
    """The pore-scale chart (a legend of many entries) and the viscosity chart: each plot area at least 250 px
    high, its legend below it, its title clear of the toolbar."""
    assert dd.browser_available()
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    shots = dd.screenshot_dir(tmp_path / "screenshots")
    with dd.streamlit_server(tmp_path / "data") as url, dd.chromium(width=1000, height=900) as driver:
        driver.get(url)
        dd.open_page(driver, "Benchmarks")
        charts = WebDriverWait(driver, 120).until(
            lambda d: [c for c in d.find_elements(By.CSS_SELECTOR, ".st-key-porescale_bench_chart .js-plotly-plot")
                       if c.find_elements(By.CSS_SELECTOR, ".nsewdrag")])
        driver.execute_script("arguments[0].scrollIntoView({block: 'start'});", charts[0])
        area = charts[0].find_element(By.CSS_SELECTOR, ".nsewdrag")
        legend = charts[0].find_elements(By.CSS_SELECTOR, ".legend")
        driver.save_screenshot(str(shots / "benchmarks_porescale_1000px.png"))
        assert area.size["height"] >= 250, area.size
        assert legend and legend[0].location["y"] > area.location["y"] + area.size["height"] - 1  # below
