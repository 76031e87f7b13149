"""In headless Chromium at 1,280 and 1,000 px with the sidebar open: the Catalog page's side-by-side values
and verdicts of three runs, its compare table (run, stress, permeability, conductivity, pack width), the
groups table's CV and the history's reason, and the Product page's lot-to-lot CV, each inside the window
once scrolled to (never sideways), with screenshots; and a link to no run said in words."""
import os

import pytest

import dashboard_driver as dd
from synthetic_logs import small_log

pytestmark = pytest.mark.e2e

if os.environ.get("LABKIT_SKIP_BROWSER") == "1":  # explicit opt-out only; reported by pytest -ra
    pytest.skip("LABKIT_SKIP_BROWSER=1: browser test skipped on request", allow_module_level=True)

#: true when the element is inside the window and on top at its centre (not clipped by a scrolled frame,
#: not under the sidebar or another element)
ON_SCREEN = """
const e = arguments[0], r = e.getBoundingClientRect();
if (r.width === 0 || r.left < 0 || r.top < 0 || r.right > window.innerWidth + 0.5 || r.bottom > window.innerHeight + 0.5)
    return false;
const top = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
return top !== null && (top === e || e.contains(top) || top.contains(e));
"""
#: a long reason, as labs write them: it must wrap inside the table, not push the column off-screen
REASON = "the mesh on the lab sheet was misread when the run was entered; corrected from the bag label"
#: the runs' file names: one a long single word as lab exports are named (a table cannot wrap it)
NAMES = ("lot0.tsv", "ISP_G2_2040_1lbft2_250F_lot4711_2026-03-14.tsv", "lot2.tsv")


def header_and_first_cell(driver, container, header):
    """The ``header`` cell of the static table in ``container`` (a widget key) and the first row's cell
    under it."""
    from selenium.webdriver.common.by import By

    table = driver.find_element(By.CSS_SELECTOR, f".st-key-{container} table")
    heads = [th.text.strip() for th in table.find_elements(By.CSS_SELECTOR, "thead th")]
    assert header in heads, (header, heads)
    th = table.find_elements(By.CSS_SELECTOR, "thead th")[heads.index(header)]
    td = table.find_elements(By.CSS_SELECTOR, "tbody tr")[0].find_elements(By.CSS_SELECTOR, "td, th")[heads.index(header)]
    return th, td


def off_screen(driver, container, headers):
    """The headers of the table in ``container`` whose header cell or first value is not inside the window
    once the table is scrolled to (vertically only)."""
    from selenium.webdriver.common.by import By

    table = driver.find_element(By.CSS_SELECTOR, f".st-key-{container} table")
    driver.execute_script("arguments[0].scrollIntoView({block: 'start'});", table)
    driver.execute_script("window.scrollBy(0, -60);")  # clear of the page's top bar
    hidden = []
    for header in headers:
        th, td = header_and_first_cell(driver, container, header)
        for element in (th, td):
            driver.execute_script("arguments[0].scrollIntoView({block: 'center', inline: 'nearest'});", element)
            if not element.text.strip() or not driver.execute_script(ON_SCREEN, element):
                hidden.append(f"{header}: {element.text!r}")
    return hidden


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Three synthetic catalog runs (tests/synthetic_logs.small_log, seeded) of one proppant at 2 and 1 lb/ft²,
    the third's mesh corrected with a reason."""
    from labkit.catalog import Catalog, reprocess

    tmp = tmp_path_factory.mktemp("catalog_layout")
    root = tmp / "data"
    with Catalog(root) as cat:
        for i, loading in enumerate(["2 lb/ft**2", "1 lb/ft**2", "2 lb/ft**2"]):
            cat.add(small_log(tmp / NAMES[i], 70 + i),
                    meta={"proppant": "P", "mesh": "20/40", "concentration": loading, "lab": "North lab",
                          "fluid": "2 % KCl brine", "operator": "A. Example"})
        cat.set_meta(3, {"mesh": "30/50"}, by="A. Example", reason=REASON)
    assert reprocess(root).line() == "processed 3, skipped 0, failed 0"
    return root


@pytest.fixture(scope="module")
def server(data):
    """One dashboard on the catalog for both window widths (each test has a browser and a session of its own;
    neither changes the catalog)."""
    with dd.streamlit_server(data) as url:
        yield url


@pytest.mark.parametrize("width", [1280, 1000])
def test_the_catalog_tables_key_columns_are_inside_the_window(data, server, tmp_path, width):
    assert dd.browser_available()
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    from labkit.present.catalog_tables import short_name
    from labkit.present.units import Units

    units = Units("field")
    stress, k, kw, w = (units.header(q) for q in ("closure_stress", "permeability", "conductivity", "width"))
    shots = dd.screenshot_dir(tmp_path / "screenshots")
    url = server
    with dd.chromium(width=width, height=900) as driver:
        wait = WebDriverWait(driver, 120)
        # a link to no run: said in words, no database path, no sample shown instead (on the landing page
        # and on the explorer's own address)
        for address in (f"{url}/?run=99", f"{url}/explorer?run=99"):
            driver.get(address)
            said = dd.wait_for_text(driver, "no such run").text
            assert "99" in said and "sqlite" not in said.lower() and str(data) not in said, said
            body = driver.find_element(By.TAG_NAME, "body").text
            assert str(data) not in body and "Traceback" not in body and "synthetic_run" not in body, address
        driver.save_screenshot(str(shots / f"no_such_run_{width}px.png"))
        driver.get(url)
        dd.open_page(driver, "Catalog")
        dd.wait_for_text(driver, "Compare runs")
        sidebar = driver.find_element(By.CSS_SELECTOR, "[data-testid='stSidebar']")
        assert sidebar.size["width"] > 150 and sidebar.location["x"] >= 0, (sidebar.size, sidebar.location)
        for i, name in enumerate(NAMES, start=1):
            dd.choose(driver, "Runs to compare", f"{i}: {name}")
        wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(@class, 'st-key-compare_side_compact')]"
                                                             "//th[contains(., 'Run 3 (lot2.tsv)')]")))
        wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, ".st-key-compare_table_compact table")))
        wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, ".st-key-compare_groups_compact table")))
        unit = units.unit("conductivity").unit
        hidden = off_screen(driver, "compare_side_compact", [stress, *(f"Run {i} ({short_name(name)}) [{unit}]"
                                                                       for i, name in enumerate(NAMES, start=1)),
                                                             "Run 2: consistent (|d| ≤ 2 u_d)",
                                                             "Run 3: consistent (|d| ≤ 2 u_d)"])
        driver.save_screenshot(str(shots / f"catalog_side_by_side_{width}px.png"))
        hidden += off_screen(driver, "compare_table_compact", ["Run", "Name", stress, k, kw, w])
        driver.save_screenshot(str(shots / f"catalog_compare_{width}px.png"))
        hidden += off_screen(driver, "compare_groups_compact", ["Group", stress, "Quantity", "Mean", "CV [%]"])
        driver.save_screenshot(str(shots / f"catalog_groups_{width}px.png"))
        # the history of the run whose mesh was corrected
        dd.choose(driver, "Run to edit", "3: lot2.tsv")
        wait.until(EC.presence_of_element_located((By.XPATH, "//*[contains(@class, 'st-key-catalog_history_compact')]"
                                                             f"//td[contains(., {REASON[:30]!r})]")))
        hidden += off_screen(driver, "catalog_history_compact", ["When", "Key", "New value", "Reason"])
        driver.save_screenshot(str(shots / f"catalog_history_{width}px.png"))
        assert not hidden, f"off screen at {width} px: {hidden}"
        assert "Traceback" not in driver.find_element(By.TAG_NAME, "body").text
        # the Product page opens on the product with runs; its lot-to-lot CV is on screen
        dd.open_page(driver, "Product")
        wait.until(EC.presence_of_element_located((By.CSS_SELECTOR, ".st-key-product_spread_compact table")))
        box = driver.find_element(By.CSS_SELECTOR, ".st-key-product_pick")  # opens on a product with runs
        shown = box.text + " ".join(i.get_attribute("value") or "" for i in box.find_elements(By.TAG_NAME, "input"))
        assert "P 20/40 (2 catalog runs)" in shown, shown
        hidden = off_screen(driver, "product_spread_compact", [stress, "Quantity", "Mean", "CV [%]"])
        driver.save_screenshot(str(shots / f"product_spread_{width}px.png"))
        assert not hidden, f"off screen at {width} px: {hidden}"
